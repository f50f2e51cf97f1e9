//! TensorBoard event files: CRC-32C, and a small independent reader (TFRecord framing with both
//! CRCs checked, protobuf decoded field by field) that reads back what the writer wrote.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hire_ppo::tensorboard::{self, EventWriter, FILE_PREFIX, FILE_VERSION, crc32c, masked_crc32c};
use hire_ppo::{ComponentMetric, MetricsRecord, MetricsWriter, Phase, Timing};

// ---- reader -------------------------------------------------------------------------------------

#[derive(Debug, Default, PartialEq)]
struct Event {
    wall_time: f64,
    step: i64,
    file_version: Option<String>,
    values: Vec<(String, f32)>,
    session_start: bool,
}

enum Field<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    Bytes(&'a [u8]),
    Fixed32([u8; 4]),
}

fn take<'a>(buf: &mut &'a [u8], n: usize) -> Result<&'a [u8], String> {
    if buf.len() < n {
        return Err(format!("truncated: need {n} bytes, have {}", buf.len()));
    }
    let (head, rest) = buf.split_at(n);
    *buf = rest;
    Ok(head)
}

fn read_varint(buf: &mut &[u8]) -> Result<u64, String> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = take(buf, 1)?[0];
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err("varint too long".into())
}

/// `(field number, value)` of every field of a protobuf message.
fn fields(mut buf: &[u8]) -> Result<Vec<(u64, Field<'_>)>, String> {
    let mut out = Vec::new();
    while !buf.is_empty() {
        let key = read_varint(&mut buf)?;
        let f = match key & 7 {
            0 => Field::Varint(read_varint(&mut buf)?),
            1 => Field::Fixed64(take(&mut buf, 8)?.try_into().unwrap()),
            2 => {
                let n = read_varint(&mut buf)? as usize;
                Field::Bytes(take(&mut buf, n)?)
            }
            5 => Field::Fixed32(take(&mut buf, 4)?.try_into().unwrap()),
            w => return Err(format!("unexpected wire type {w}")),
        };
        out.push((key >> 3, f));
    }
    Ok(out)
}

fn decode_event(data: &[u8]) -> Result<Event, String> {
    let mut e = Event::default();
    for (n, f) in fields(data)? {
        match (n, f) {
            (1, Field::Fixed64(b)) => e.wall_time = f64::from_le_bytes(b),
            (2, Field::Varint(v)) => e.step = v as i64,
            (3, Field::Bytes(b)) => e.file_version = Some(String::from_utf8(b.to_vec()).map_err(|x| x.to_string())?),
            (5, Field::Bytes(summary)) => {
                for (n, f) in fields(summary)? {
                    let (1, Field::Bytes(value)) = (n, f) else { return Err(format!("Summary field {n}")) };
                    let (mut tag, mut x) = (None, None);
                    for (n, f) in fields(value)? {
                        match (n, f) {
                            (1, Field::Bytes(b)) => {
                                tag = Some(String::from_utf8(b.to_vec()).map_err(|x| x.to_string())?)
                            }
                            (2, Field::Fixed32(b)) => x = Some(f32::from_le_bytes(b)),
                            _ => return Err(format!("Value field {n}")),
                        }
                    }
                    e.values.push((tag.ok_or("Value without tag")?, x.ok_or("Value without simple_value")?));
                }
            }
            (7, Field::Bytes(log)) => {
                for (n, f) in fields(log)? {
                    if let (1, Field::Varint(status)) = (n, f) {
                        e.session_start = status == 1;
                    }
                }
            }
            _ => return Err(format!("Event field {n}")),
        }
    }
    Ok(e)
}

/// The records' data of a TFRecord stream, both CRCs checked.
fn records(mut buf: &[u8]) -> Result<Vec<&[u8]>, String> {
    let mut out = Vec::new();
    while !buf.is_empty() {
        let len_bytes = take(&mut buf, 8)?;
        let len_crc = u32::from_le_bytes(take(&mut buf, 4)?.try_into().unwrap());
        if len_crc != masked_crc32c(len_bytes) {
            return Err("length CRC mismatch".into());
        }
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
        let data = take(&mut buf, len)?;
        let data_crc = u32::from_le_bytes(take(&mut buf, 4)?.try_into().unwrap());
        if data_crc != masked_crc32c(data) {
            return Err("data CRC mismatch".into());
        }
        out.push(data);
    }
    Ok(out)
}

fn parse(bytes: &[u8]) -> Result<Vec<Event>, String> {
    records(bytes)?.into_iter().map(decode_event).collect()
}

fn read_events(path: &Path) -> Vec<Event> {
    parse(&std::fs::read(path).unwrap()).unwrap()
}

fn event_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with(FILE_PREFIX))
        .collect();
    v.sort();
    v
}

// ---- fixtures -----------------------------------------------------------------------------------

fn record(update: u64) -> MetricsRecord {
    let u = update as f32;
    MetricsRecord {
        update,
        global_step: (update + 1) * 128,
        phase: Phase::Train,
        sps: 1000.0 + f64::from(u),
        episodes: 3 + update,
        return_mean: Some(0.5 + f64::from(u)),
        return_median: None,
        success_rate: Some(0.25),
        length_mean: Some(40.0),
        explore_cells: Some(7.5),
        explore_states: None,
        explore_rooms: None,
        policy_loss: -0.01 * u,
        value_loss: 0.2,
        entropy: 1.9 - 0.1 * u,
        approx_kl: 0.01,
        clip_frac: 0.1,
        explained_variance: 0.3,
        grad_norm: 0.4,
        adv_std: 0.05,
        adv_int_std: None,
        lr: 2.5e-4,
        beta: 0.25,
        intrinsic_mean: 0.7,
        components: vec![
            ComponentMetric { name: "re3".into(), mean: 0.7 + u, std: 0.1 },
            ComponentMetric { name: "icm".into(), mean: 0.3, std: 0.05 * u },
        ],
        time: Timing {
            env_s: 0.5,
            inference_s: 0.25,
            reward_compute_s: 0.125,
            reward_update_s: 0.0,
            ppo_s: 1.5,
            total_s: 2.5,
        },
    }
}

/// The number fields of `metrics.jsonl`'s line for `r`, flattened here independently of the writer.
fn jsonl_numbers(r: &MetricsRecord) -> BTreeMap<String, f32> {
    let v: serde_json::Value = serde_json::from_str(&serde_json::to_string(r).unwrap()).unwrap();
    let mut out = BTreeMap::new();
    for (k, x) in v.as_object().unwrap() {
        match x {
            serde_json::Value::Number(n) => {
                out.insert(k.clone(), n.as_f64().unwrap() as f32);
            }
            serde_json::Value::Object(m) => {
                for (k2, y) in m {
                    out.insert(format!("{k}/{k2}"), y.as_f64().unwrap() as f32);
                }
            }
            serde_json::Value::Array(a) => {
                for c in a {
                    let name = c["name"].as_str().unwrap();
                    out.insert(format!("{k}/{name}/mean"), c["mean"].as_f64().unwrap() as f32);
                    out.insert(format!("{k}/{name}/std"), c["std"].as_f64().unwrap() as f32);
                }
            }
            _ => {}
        }
    }
    out
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

// ---- tests --------------------------------------------------------------------------------------

#[test]
fn crc32c_matches_the_check_value() {
    assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    assert_eq!(crc32c(b""), 0);
    assert_eq!(masked_crc32c(b""), 0xa282_ead8);
    // ((0xE3069283 >> 15) | (0xE3069283 << 17)) + 0xa282ead8, wrapping.
    assert_eq!(masked_crc32c(b"123456789"), 0x2507_C60D_u32.wrapping_add(0xa282_ead8));
}

#[test]
fn written_records_read_back_with_their_tags_values_and_steps() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(dir.path()).unwrap();
    let recs: Vec<MetricsRecord> = (0..4).map(record).collect();
    for r in &recs {
        w.write_record(r).unwrap();
    }
    let path = w.path().to_path_buf();
    drop(w);
    assert_eq!(event_files(dir.path()), std::slice::from_ref(&path));
    let name = path.file_name().unwrap().to_str().unwrap();
    let secs: u64 = name.strip_prefix(FILE_PREFIX).unwrap().split('.').next().unwrap().parse().unwrap();
    assert!((secs as f64 - now()).abs() < 120.0, "{name}");

    let events = read_events(&path);
    assert_eq!(events.len(), 1 + recs.len());
    assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
    assert!(events[0].values.is_empty());
    for (e, r) in events[1..].iter().zip(&recs) {
        assert_eq!(e.file_version, None);
        assert_eq!(e.step, r.global_step as i64);
        assert!((e.wall_time - now()).abs() < 120.0, "{}", e.wall_time);
        let got: BTreeMap<String, f32> = e.values.iter().cloned().collect();
        assert_eq!(got.len(), e.values.len(), "duplicate tags");
        // Every number of the metrics.jsonl line, by the same name.
        assert_eq!(got, jsonl_numbers(r));
        // Spot checks against the record's fields.
        assert_eq!(got["global_step"], r.global_step as f32);
        assert_eq!(got["update"], r.update as f32);
        assert_eq!(got["entropy"], r.entropy);
        assert_eq!(got["return_mean"], r.return_mean.unwrap() as f32);
        assert_eq!(got["lr"], r.lr as f32);
        assert_eq!(got["time/ppo_s"], r.time.ppo_s as f32);
        assert_eq!(got["components/re3/mean"], r.components[0].mean);
        assert_eq!(got["components/icm/std"], r.components[1].std);
        // `None` and strings are left out.
        assert!(!got.contains_key("return_median") && !got.contains_key("explore_states"));
        assert!(!got.contains_key("phase") && !got.keys().any(|k| k.ends_with("/name")));
    }
    assert_eq!(tensorboard::scalars(&recs[0]).unwrap(), events[1].values);
}

#[test]
fn metrics_writer_writes_events_and_resume_starts_a_new_file() {
    let dir = tempfile::tempdir().unwrap();
    let names = vec!["re3".to_string(), "icm".to_string()];
    let mut w = MetricsWriter::create(dir.path(), &names).unwrap();
    for u in 0..4 {
        w.write(&record(u)).unwrap();
    }
    drop(w);
    let first = event_files(dir.path());
    assert_eq!(first.len(), 1);
    let before = std::fs::read(&first[0]).unwrap();
    let steps: Vec<i64> = read_events(&first[0]).iter().map(|e| e.step).collect();
    assert_eq!(steps, [0, 128, 256, 384, 512]);

    // Resume from the checkpoint after update 1: a second file, the first untouched.
    let mut w = MetricsWriter::resume(dir.path(), &names, Some(1)).unwrap();
    for u in 2..5 {
        w.write(&record(u)).unwrap();
    }
    drop(w);
    let files = event_files(dir.path());
    assert_eq!(files.len(), 2, "{files:?}");
    assert_eq!(files[0], first[0], "the new file sorts after the old one");
    assert_eq!(std::fs::read(&files[0]).unwrap(), before);
    let events = read_events(&files[1]);
    assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
    // SessionLog START at the first step after the checkpoint's (update 1, step 256).
    assert!(events[1].session_start && events[1].values.is_empty());
    assert_eq!(events[1].step, 257);
    let steps: Vec<i64> = events[2..].iter().map(|e| e.step).collect();
    assert_eq!(steps, [384, 512, 640]);
    for (e, u) in events[2..].iter().zip(2..) {
        assert_eq!(e.values.iter().cloned().collect::<BTreeMap<_, _>>(), jsonl_numbers(&record(u)));
    }

    // Resume with no update kept: START at step 0 drops everything before.
    drop(MetricsWriter::resume(dir.path(), &names, None).unwrap());
    let files = event_files(dir.path());
    assert_eq!(files.len(), 3);
    let events = read_events(&files[2]);
    assert!(events[1].session_start);
    assert_eq!(events[1].step, 0);
}

#[test]
fn truncated_or_corrupt_files_are_detected() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(dir.path()).unwrap();
    for u in 0..3 {
        w.write_record(&record(u)).unwrap();
    }
    let bytes = std::fs::read(w.path()).unwrap();
    assert_eq!(parse(&bytes).unwrap().len(), 4);
    let first_len = 16 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    // Cut inside the last record's data, its trailing CRC, its header, and the first record.
    for cut in [bytes.len() - 1, bytes.len() - 4, bytes.len() - 30, first_len + 3, first_len + 10, 5, 14] {
        let err = parse(&bytes[..cut]).unwrap_err();
        assert!(err.contains("truncated"), "cut at {cut}: {err}");
    }
    // Whole records only: the prefix of complete records reads.
    assert_eq!(parse(&bytes[..first_len]).unwrap().len(), 1);
    // A flipped bit in the data or the length is caught by the CRCs.
    let mut bad = bytes.clone();
    bad[first_len + 20] ^= 1;
    assert!(parse(&bad).unwrap_err().contains("data CRC"));
    let mut bad = bytes;
    bad[first_len] ^= 1;
    assert!(parse(&bad).unwrap_err().contains("length CRC"));
}

#[test]
fn an_unwritable_directory_is_an_error_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"").unwrap();
    let err = EventWriter::create(&file).unwrap_err();
    match &err {
        hire_core::Error::Io { path, .. } => assert!(path.starts_with(&file), "{err}"),
        other => panic!("{other}"),
    }
}
