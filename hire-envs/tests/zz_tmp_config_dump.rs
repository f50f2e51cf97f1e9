// TEMPORARY (removed before hand-back): dumps parse/from_family results to compare a refactor.
use hire_envs::minigrid::EnvConfig;
use hire_envs::minigrid::config::{Family, all_known_ids, parse};

#[test]
fn dump() {
    let mut out = String::new();
    let mut ids = all_known_ids();
    let extra: Vec<String> = all_known_ids()
        .iter()
        .flat_map(|id| {
            let mut v =
                vec![id.to_lowercase(), id.replace("MiniGrid-", "").replace("-v0", ""), id.replace("-v0", "-v1")];
            for n in [
                "0", "1", "2", "3", "4", "5", "6", "7", "9", "10", "12", "17", "25", "26", "66", "67", "255", "256",
                "x", "",
            ] {
                let mut s = String::new();
                let mut prev = false;
                for ch in id.chars() {
                    if ch.is_ascii_digit() {
                        if !prev {
                            s.push_str(n);
                        }
                        prev = true;
                    } else {
                        prev = false;
                        s.push(ch);
                    }
                }
                v.push(s);
            }
            v
        })
        .collect();
    ids.extend(extra);
    ids.extend(
        [
            "",
            "foo",
            "Empty-Random-3x3",
            "Memorys7",
            "MemoryS8Random",
            "PutNear-6x6-N19",
            "Fetch-5x5-N0",
            "MultiRoom-N4-S5",
            "MultiRoom-N4",
            "MultiRoom-N0-S4",
            "LockedRoomS",
            "lavagaps",
            "ObstructedMaze-3Q",
        ]
        .map(String::from),
    );
    for id in &ids {
        out.push_str(&format!("{id:?} => {:?}\n", parse(id).map_err(|e| e.to_string())));
    }
    let mut fams = vec![Family::FourRooms, Family::Unlock, Family::UnlockPickup, Family::BlockedUnlockPickup];
    for a in 1..14 {
        for b in 1..6 {
            fams.push(Family::KeyCorridor { room_size: a, rows: b });
            fams.push(Family::MultiRoom { min_rooms: b, max_rooms: a, max_room_size: b + 3 });
            fams.push(Family::Crossing { size: a, crossings: b, lava: a % 2 == 0 });
            fams.push(Family::Fetch { size: a, objs: b });
            fams.push(Family::PutNear { size: a, objs: b });
        }
        fams.push(Family::MultiRoom { min_rooms: a, max_rooms: a, max_room_size: 5 });
        fams.push(Family::MultiRoom { min_rooms: a, max_rooms: a, max_room_size: 10 });
        for r in [false, true] {
            fams.push(Family::Empty { size: a, random_start: r });
            fams.push(Family::DynamicObstacles { size: a, n_obstacles: a / 2, random_start: r });
            fams.push(Family::Memory { size: a, random_length: r });
            fams.push(Family::ObstructedMaze1 { key_in_box: r, blocked: a % 2 == 0 });
        }
        fams.push(Family::DoorKey { size: a });
        fams.push(Family::LockedRoom { size: a + 6 });
        fams.push(Family::DistShift { strip2_row: 2 + a % 2 * 3 });
        fams.push(Family::LavaGap { size: a });
        fams.push(Family::RedBlueDoors { size: a });
        fams.push(Family::GoToDoor { size: a });
    }
    for id in all_known_ids() {
        fams.push(parse(&id).unwrap().family);
    }
    for f in fams {
        let c: EnvConfig = EnvConfig::from_family(f);
        out.push_str(&format!("{c:?}\n"));
    }
    std::fs::write(std::env::var("DUMP").unwrap(), out).unwrap();
}
