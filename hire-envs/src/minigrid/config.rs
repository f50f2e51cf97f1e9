//! Environment ids: parsing sizes out of ids, the registered defaults, and "did you mean".

use hire_core::{Error, Result};

/// Largest grid side accepted from an id (keeps a typo like `Empty-5000x5000` from allocating).
pub const MAX_SIDE: i32 = 255;

/// An environment family with its constructor parameters (MiniGrid's class + kwargs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Family {
    Empty {
        size: i32,
        random_start: bool,
    },
    DoorKey {
        size: i32,
    },
    KeyCorridor {
        room_size: i32,
        rows: i32,
    },
    MultiRoom {
        min_rooms: i32,
        max_rooms: i32,
        max_room_size: i32,
    },
    FourRooms,
    LockedRoom {
        size: i32,
    },
    DynamicObstacles {
        size: i32,
        n_obstacles: i32,
        random_start: bool,
    },
    Unlock,
    UnlockPickup,
    BlockedUnlockPickup,
    /// ObstructedMaze with 1 x 2 rooms (`1Dl`, `1Dlh`, `1Dlhb`).
    ObstructedMaze1 {
        key_in_box: bool,
        blocked: bool,
    },
    /// ObstructedMaze with 3 x 3 rooms (`2Dl` ... `Full`); `v1` places keys after all doors.
    ObstructedMazeFull {
        agent_room: (i32, i32),
        key_in_box: bool,
        blocked: bool,
        quarters: i32,
        rooms_visited: i32,
        v1: bool,
    },
    DistShift {
        strip2_row: i32,
    },
    LavaGap {
        size: i32,
    },
    Crossing {
        size: i32,
        crossings: i32,
        lava: bool,
    },
    RedBlueDoors {
        size: i32,
    },
    Fetch {
        size: i32,
        objs: i32,
    },
    GoToDoor {
        size: i32,
    },
    PutNear {
        size: i32,
        objs: i32,
    },
    Memory {
        size: i32,
        random_length: bool,
    },
}

/// Everything fixed at construction: family, grid size, step limit, visibility, actions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnvConfig {
    /// Canonical gymnasium-style id, e.g. `MiniGrid-KeyCorridorS8R5-v0`.
    pub id: String,
    pub family: Family,
    pub width: i32,
    pub height: i32,
    pub max_steps: u32,
    pub see_through_walls: bool,
    pub n_actions: u32,
}

/// The family names used in the registry, with their listed ids.
pub const FAMILIES: &[(&str, &[&str])] = &[
    ("Empty", &["Empty-5x5", "Empty-Random-5x5", "Empty-6x6", "Empty-Random-6x6", "Empty-8x8", "Empty-16x16"]),
    ("DoorKey", &["DoorKey-5x5", "DoorKey-6x6", "DoorKey-8x8", "DoorKey-16x16"]),
    (
        "KeyCorridor",
        &[
            "KeyCorridorS3R1",
            "KeyCorridorS3R2",
            "KeyCorridorS3R3",
            "KeyCorridorS4R3",
            "KeyCorridorS5R3",
            "KeyCorridorS6R3",
            "KeyCorridorS8R5",
            "KeyCorridorS9R6",
            "KeyCorridorS10R7",
        ],
    ),
    (
        "MultiRoom",
        &[
            "MultiRoom-N2-S4",
            "MultiRoom-N4-S5",
            "MultiRoom-N4-S5-v1",
            "MultiRoom-N6",
            "MultiRoom-N7-S8",
            "MultiRoom-N10-S10",
            "MultiRoom-N12-S10",
        ],
    ),
    ("FourRooms", &["FourRooms"]),
    ("LockedRoom", &["LockedRoom"]),
    (
        "Dynamic-Obstacles",
        &[
            "Dynamic-Obstacles-5x5",
            "Dynamic-Obstacles-Random-5x5",
            "Dynamic-Obstacles-6x6",
            "Dynamic-Obstacles-Random-6x6",
            "Dynamic-Obstacles-8x8",
            "Dynamic-Obstacles-16x16",
        ],
    ),
    ("Unlock", &["Unlock"]),
    ("UnlockPickup", &["UnlockPickup"]),
    ("BlockedUnlockPickup", &["BlockedUnlockPickup"]),
    (
        "ObstructedMaze",
        &[
            "ObstructedMaze-1Dl",
            "ObstructedMaze-1Dlh",
            "ObstructedMaze-1Dlhb",
            "ObstructedMaze-2Dl",
            "ObstructedMaze-2Dlh",
            "ObstructedMaze-2Dlhb",
            "ObstructedMaze-1Q",
            "ObstructedMaze-2Q",
            "ObstructedMaze-Full",
            "ObstructedMaze-2Dlhb-v1",
            "ObstructedMaze-1Q-v1",
            "ObstructedMaze-2Q-v1",
            "ObstructedMaze-Full-v1",
        ],
    ),
    ("DistShift", &["DistShift1", "DistShift2"]),
    ("LavaGap", &["LavaGapS5", "LavaGapS6", "LavaGapS7"]),
    (
        "Crossing",
        &[
            "SimpleCrossingS9N1",
            "SimpleCrossingS9N2",
            "SimpleCrossingS9N3",
            "SimpleCrossingS11N5",
            "LavaCrossingS9N1",
            "LavaCrossingS9N2",
            "LavaCrossingS9N3",
            "LavaCrossingS11N5",
        ],
    ),
    ("RedBlueDoors", &["RedBlueDoors-6x6", "RedBlueDoors-8x8"]),
    ("Fetch", &["Fetch-5x5-N2", "Fetch-6x6-N2", "Fetch-8x8-N3"]),
    ("GoToDoor", &["GoToDoor-5x5", "GoToDoor-6x6", "GoToDoor-8x8"]),
    ("PutNear", &["PutNear-6x6-N2", "PutNear-8x8-N3"]),
    ("Memory", &["MemoryS7", "MemoryS9", "MemoryS11", "MemoryS13", "MemoryS13Random", "MemoryS17Random"]),
];

/// Known ids of a family (canonical `MiniGrid-...-v0` form).
pub fn known_ids(family: &str) -> Vec<String> {
    FAMILIES
        .iter()
        .filter(|f| f.0 == family)
        .flat_map(|f| f.1.iter())
        .map(|s| if s.ends_with("-v1") { format!("MiniGrid-{s}") } else { format!("MiniGrid-{s}-v0") })
        .collect()
}

/// All known ids of all families.
pub fn all_known_ids() -> Vec<String> {
    FAMILIES.iter().flat_map(|f| known_ids(f.0)).collect()
}

/// Strips `MiniGrid-` and `-vN`, lower-cases; returns the body and the version (the workspace's
/// one env-id normaliser, [`hire_core::registry::env_id_parts`]). A `backend:` id is no MiniGrid
/// id: it comes back whole, so that no family matches it.
fn normalise(id: &str) -> (String, u32) {
    let parts = hire_core::registry::env_id_parts(id);
    if parts.backend.is_some() {
        return (id.trim().to_ascii_lowercase(), 0);
    }
    (parts.body, parts.version.unwrap_or(0))
}

/// Parses `NxN` (both sides equal).
fn square(s: &str) -> Option<i32> {
    let (a, b) = s.split_once('x')?;
    let a: i32 = a.parse().ok()?;
    (b.parse::<i32>().ok()? == a).then_some(a)
}

/// Parses `S{a}R{b}`-style pairs: `prefix_a{a}prefix_b{b}`.
fn two_numbers(s: &str, a: char, b: char) -> Option<(i32, i32)> {
    let s = s.strip_prefix(a)?;
    let (x, y) = s.split_once(b)?;
    Some((x.parse().ok()?, y.parse().ok()?))
}

/// Which family a (normalised) id belongs to, by its shape only (sizes unchecked).
pub fn family_name_of(id: &str) -> Option<&'static str> {
    let (s, _) = normalise(id);
    let name = if s.starts_with("empty-") {
        "Empty"
    } else if s.starts_with("doorkey-") {
        "DoorKey"
    } else if s.starts_with("keycorridor") {
        "KeyCorridor"
    } else if s.starts_with("multiroom-") {
        "MultiRoom"
    } else if s == "fourrooms" {
        "FourRooms"
    } else if s.starts_with("lockedroom") {
        "LockedRoom"
    } else if s.starts_with("dynamic-obstacles-") {
        "Dynamic-Obstacles"
    } else if s == "unlock" {
        "Unlock"
    } else if s == "unlockpickup" {
        "UnlockPickup"
    } else if s == "blockedunlockpickup" {
        "BlockedUnlockPickup"
    } else if s.starts_with("obstructedmaze-") {
        "ObstructedMaze"
    } else if s.starts_with("distshift") {
        "DistShift"
    } else if s.starts_with("lavagaps") {
        "LavaGap"
    } else if s.starts_with("simplecrossings") || s.starts_with("lavacrossings") {
        "Crossing"
    } else if s.starts_with("redbluedoors-") {
        "RedBlueDoors"
    } else if s.starts_with("fetch-") {
        "Fetch"
    } else if s.starts_with("gotodoor-") {
        "GoToDoor"
    } else if s.starts_with("putnear-") {
        "PutNear"
    } else if s.starts_with("memorys") {
        "Memory"
    } else {
        return None;
    };
    Some(name)
}

fn bad(id: &str, why: impl std::fmt::Display) -> Error {
    Error::Env(format!("`{id}`: {why}"))
}

fn check_side(id: &str, what: &str, v: i32, min: i32) -> Result<()> {
    if v < min || v > MAX_SIDE {
        return Err(bad(id, format!("{what} must be in {min}..={MAX_SIDE}, got {v}")));
    }
    Ok(())
}

fn unknown(id: &str) -> Error {
    let ids = all_known_ids();
    let near = hire_core::registry::closest_env_ids(id, &ids, 3);
    Error::Unknown(format!("unknown MiniGrid env `{id}`; closest known ids: {}", hire_core::registry::quote(&near)))
}

/// Parses an id (`MiniGrid-X-v0`, `X`, any case) into its configuration, checking sizes.
pub fn parse(id: &str) -> Result<EnvConfig> {
    let (s, version) = normalise(id);
    let fam_name = family_name_of(id).ok_or_else(|| unknown(id))?;
    let rest = |p: &str| s.strip_prefix(p).unwrap_or("");
    use Family::*;
    let family = match fam_name {
        "Empty" => parse_empty(id, rest("empty-"))?,
        "DoorKey" => {
            let size = square(rest("doorkey-")).ok_or_else(|| unknown(id))?;
            check_side(id, "size", size, 5)?;
            DoorKey { size }
        }
        "KeyCorridor" => parse_keycorridor(id, rest("keycorridor"))?,
        "MultiRoom" => parse_multiroom(id, rest("multiroom-"), version)?,
        "FourRooms" => FourRooms,
        "LockedRoom" => parse_lockedroom(id, rest("lockedroom"))?,
        "Dynamic-Obstacles" => parse_dynamic_obstacles(id, rest("dynamic-obstacles-"))?,
        "Unlock" => Unlock,
        "UnlockPickup" => UnlockPickup,
        "BlockedUnlockPickup" => BlockedUnlockPickup,
        "ObstructedMaze" => parse_obstructedmaze(id, rest("obstructedmaze-"), version)?,
        "DistShift" => match rest("distshift") {
            "1" => DistShift { strip2_row: 2 },
            "2" => DistShift { strip2_row: 5 },
            _ => return Err(unknown(id)),
        },
        "LavaGap" => {
            let size: i32 = rest("lavagaps").parse().map_err(|_| unknown(id))?;
            check_side(id, "size", size, 5)?;
            LavaGap { size }
        }
        "Crossing" => {
            let lava = s.starts_with("lava");
            let r = if lava { rest("lavacrossing") } else { rest("simplecrossing") };
            parse_crossing(id, r, lava)?
        }
        "RedBlueDoors" => {
            let size = square(rest("redbluedoors-")).ok_or_else(|| unknown(id))?;
            check_side(id, "size", size, 4)?;
            RedBlueDoors { size }
        }
        "Fetch" | "PutNear" => {
            let r = if fam_name == "Fetch" { rest("fetch-") } else { rest("putnear-") };
            parse_objects(id, fam_name, r)?
        }
        "GoToDoor" => {
            let size = square(rest("gotodoor-")).ok_or_else(|| unknown(id))?;
            check_side(id, "size", size, 5)?;
            GoToDoor { size }
        }
        "Memory" => parse_memory(id, rest("memorys"))?,
        _ => return Err(unknown(id)),
    };
    Ok(EnvConfig::from_family(family))
}

/// `Empty-[Random-]NxN`.
fn parse_empty(id: &str, r: &str) -> Result<Family> {
    use Family::*;
    let (random_start, r) = match r.strip_prefix("random-") {
        Some(r) => (true, r),
        None => (false, r),
    };
    let size = square(r).ok_or_else(|| unknown(id))?;
    check_side(id, "size", size, if random_start { 4 } else { 3 })?;
    Ok(Empty { size, random_start })
}

/// `KeyCorridorSxRy`.
fn parse_keycorridor(id: &str, r: &str) -> Result<Family> {
    use Family::*;
    let (room_size, rows) = two_numbers(r, 's', 'r').ok_or_else(|| unknown(id))?;
    check_side(id, "room size S", room_size, 3)?;
    check_side(id, "rows R", rows, 1)?;
    if (room_size - 1) * rows + 1 > MAX_SIDE {
        return Err(bad(id, "grid too tall"));
    }
    Ok(KeyCorridor { room_size, rows })
}

/// `MultiRoom-Nn[-Ss]`.
fn parse_multiroom(id: &str, r: &str, version: u32) -> Result<Family> {
    use Family::*;
    let (n, max_room_size) = match r.split_once("-s") {
        Some((n, sz)) => (n, sz.parse::<i32>().map_err(|_| unknown(id))?),
        None => (r, 10),
    };
    let n: i32 = n.strip_prefix('n').and_then(|n| n.parse().ok()).ok_or_else(|| unknown(id))?;
    // minigrid registers MultiRoom-N4-S5-v0 with 6 rooms (v1 has 4).
    let rooms = if n == 4 && max_room_size == 5 && version == 0 { 6 } else { n };
    if rooms < 1 {
        return Err(bad(id, "needs at least one room"));
    }
    if !(4..=25).contains(&max_room_size) {
        return Err(bad(id, format!("room size S must be in 4..=25, got {max_room_size}")));
    }
    // A chain of rooms of side >= 4 sharing walls covers >= 9 cells per room of the
    // 25 x 24 usable area, so more than 66 rooms can never be placed.
    if rooms > 66 {
        return Err(bad(id, format!("{rooms} rooms cannot fit in the 25 x 25 grid")));
    }
    Ok(MultiRoom { min_rooms: rooms, max_rooms: rooms, max_room_size })
}

/// `LockedRoom[Ss]`.
fn parse_lockedroom(id: &str, r: &str) -> Result<Family> {
    use Family::*;
    let size =
        if r.is_empty() { 19 } else { r.strip_prefix('s').and_then(|v| v.parse().ok()).ok_or_else(|| unknown(id))? };
    check_side(id, "size", size, 10)?;
    Ok(LockedRoom { size })
}

/// `Dynamic-Obstacles-[Random-]NxN`.
fn parse_dynamic_obstacles(id: &str, r: &str) -> Result<Family> {
    use Family::*;
    let (random_start, r) = match r.strip_prefix("random-") {
        Some(r) => (true, r),
        None => (false, r),
    };
    let size = square(r).ok_or_else(|| unknown(id))?;
    check_side(id, "size", size, 4)?;
    // Registered sizes use size / 2 obstacles (5x5 -> 2, 8x8 -> 4, 16x16 -> 8).
    Ok(DynamicObstacles { size, n_obstacles: size / 2, random_start })
}

/// `ObstructedMaze-{1Dl,1Dlh,1Dlhb,2Dl,2Dlh,2Dlhb,1Q,2Q,Full}`.
fn parse_obstructedmaze(id: &str, r: &str, version: u32) -> Result<Family> {
    use Family::*;
    let (key_in_box, blocked) = (true, true);
    Ok(match r {
        "1dl" => ObstructedMaze1 { key_in_box: false, blocked: false },
        "1dlh" => ObstructedMaze1 { key_in_box: true, blocked: false },
        "1dlhb" => ObstructedMaze1 { key_in_box, blocked },
        v @ ("2dl" | "2dlh" | "2dlhb" | "1q" | "2q" | "full") => {
            let (agent_room, kib, bl, quarters, rooms_visited) = match v {
                "2dl" => ((2, 1), false, false, 1, 4),
                "2dlh" => ((2, 1), true, false, 1, 4),
                "2dlhb" => ((2, 1), true, true, 1, 4),
                "1q" => ((1, 1), true, true, 1, 5),
                "2q" => ((2, 1), true, true, 2, 11),
                _ => ((1, 1), true, true, 4, 25),
            };
            ObstructedMazeFull { agent_room, key_in_box: kib, blocked: bl, quarters, rooms_visited, v1: version >= 1 }
        }
        _ => return Err(unknown(id)),
    })
}

/// `{Simple,Lava}CrossingSsNn` (the prefix already stripped).
fn parse_crossing(id: &str, r: &str, lava: bool) -> Result<Family> {
    use Family::*;
    let (size, crossings) = two_numbers(r, 's', 'n').ok_or_else(|| unknown(id))?;
    check_side(id, "size", size, 5)?;
    if size % 2 == 0 {
        return Err(bad(id, format!("size must be odd, got {size}")));
    }
    if crossings < 0 {
        return Err(bad(id, "negative number of crossings"));
    }
    Ok(Crossing { size, crossings, lava })
}

/// `Fetch-NxN-Nk` and `PutNear-NxN-Nk` (the prefix already stripped).
fn parse_objects(id: &str, fam_name: &str, r: &str) -> Result<Family> {
    use Family::*;
    let (sz, n) = r.split_once("-n").ok_or_else(|| unknown(id))?;
    let size = square(sz).ok_or_else(|| unknown(id))?;
    let objs: i32 = n.parse().map_err(|_| unknown(id))?;
    check_side(id, "size", size, if fam_name == "Fetch" { 4 } else { 5 })?;
    // Objects (plus the agent) must fit the interior; PutNear also needs distinct kinds.
    let limit = ((size - 2) * (size - 2) - 1).min(if fam_name == "PutNear" { 18 } else { i32::MAX });
    if objs < 1 || objs > limit {
        return Err(bad(id, format!("number of objects must be in 1..={limit}, got {objs}")));
    }
    Ok(if fam_name == "Fetch" { Fetch { size, objs } } else { PutNear { size, objs } })
}

/// `MemorySn[Random]`.
fn parse_memory(id: &str, r: &str) -> Result<Family> {
    use Family::*;
    let (n, random_length) = match r.strip_suffix("random") {
        Some(n) => (n, true),
        None => (r, false),
    };
    let size: i32 = n.parse().map_err(|_| unknown(id))?;
    check_side(id, "size", size, 7)?;
    if size % 2 == 0 {
        return Err(bad(id, format!("size must be odd, got {size}")));
    }
    Ok(Memory { size, random_length })
}

impl EnvConfig {
    /// Derives size, step limit, visibility and action count as the MiniGrid constructors do.
    pub fn from_family(family: Family) -> Self {
        use Family::*;
        let name = registered_name(&family);
        let (w, h, max_steps, see, n_actions) = geometry(&family);
        let v1 =
            matches!(family, ObstructedMazeFull { v1: true, .. } | MultiRoom { max_rooms: 4, max_room_size: 5, .. });
        let id = format!("MiniGrid-{name}-v{}", if v1 { 1 } else { 0 });
        EnvConfig { id, family, width: w, height: h, max_steps, see_through_walls: see, n_actions }
    }
}

/// The id's name part, between `MiniGrid-` and the version (`KeyCorridorS10R7`).
fn registered_name(family: &Family) -> String {
    use Family::*;
    match family {
        Empty { size, random_start } => {
            if *random_start {
                format!("Empty-Random-{size}x{size}")
            } else {
                format!("Empty-{size}x{size}")
            }
        }
        DoorKey { size } => format!("DoorKey-{size}x{size}"),
        KeyCorridor { room_size, rows } => format!("KeyCorridorS{room_size}R{rows}"),
        MultiRoom { max_rooms, max_room_size, .. } => match (max_rooms, max_room_size) {
            // minigrid's own quirk: `MultiRoom-N4-S5-v0` has 6 rooms, `-v1` has 4.
            (6, 5) | (4, 5) => "MultiRoom-N4-S5".to_string(),
            (6, 10) => "MultiRoom-N6".to_string(),
            _ => format!("MultiRoom-N{max_rooms}-S{max_room_size}"),
        },
        FourRooms => "FourRooms".into(),
        LockedRoom { size } => {
            if *size == 19 {
                "LockedRoom".into()
            } else {
                format!("LockedRoomS{size}")
            }
        }
        DynamicObstacles { size, random_start, .. } => {
            if *random_start {
                format!("Dynamic-Obstacles-Random-{size}x{size}")
            } else {
                format!("Dynamic-Obstacles-{size}x{size}")
            }
        }
        Unlock => "Unlock".into(),
        UnlockPickup => "UnlockPickup".into(),
        BlockedUnlockPickup => "BlockedUnlockPickup".into(),
        ObstructedMaze1 { key_in_box, blocked } => {
            format!("ObstructedMaze-1Dl{}{}", if *key_in_box { "h" } else { "" }, if *blocked { "b" } else { "" })
        }
        ObstructedMazeFull { key_in_box, blocked, quarters, agent_room, .. } => {
            let n = match (quarters, agent_room, key_in_box, blocked) {
                (1, (2, 1), false, _) => "2Dl".to_string(),
                (1, (2, 1), true, false) => "2Dlh".to_string(),
                (1, (2, 1), true, true) => "2Dlhb".to_string(),
                (1, _, _, _) => "1Q".to_string(),
                (2, _, _, _) => "2Q".to_string(),
                _ => "Full".to_string(),
            };
            format!("ObstructedMaze-{n}")
        }
        DistShift { strip2_row } => format!("DistShift{}", if *strip2_row == 2 { 1 } else { 2 }),
        LavaGap { size } => format!("LavaGapS{size}"),
        Crossing { size, crossings, lava } => {
            format!("{}CrossingS{size}N{crossings}", if *lava { "Lava" } else { "Simple" })
        }
        RedBlueDoors { size } => format!("RedBlueDoors-{size}x{size}"),
        Fetch { size, objs } => format!("Fetch-{size}x{size}-N{objs}"),
        GoToDoor { size } => format!("GoToDoor-{size}x{size}"),
        PutNear { size, objs } => format!("PutNear-{size}x{size}-N{objs}"),
        Memory { size, random_length } => format!("MemoryS{size}{}", if *random_length { "Random" } else { "" }),
    }
}

/// `(width, height, max_steps, see_through_walls, n_actions)` as the family's constructor sets them.
fn geometry(family: &Family) -> (i32, i32, u32, bool, u32) {
    use Family::*;
    let sq = |n: i32| (n * n) as u32;
    match family {
        Empty { size, .. } => (*size, *size, 4 * sq(*size), true, 7),
        DoorKey { size } => (*size, *size, 10 * sq(*size), false, 7),
        KeyCorridor { room_size, rows } => {
            ((room_size - 1) * 3 + 1, (room_size - 1) * rows + 1, 30 * sq(*room_size), false, 7)
        }
        MultiRoom { max_rooms, .. } => (25, 25, 20 * *max_rooms as u32, false, 7),
        FourRooms => (19, 19, 100, false, 7),
        LockedRoom { size } => (*size, *size, 10 * *size as u32, false, 7),
        DynamicObstacles { size, .. } => (*size, *size, 4 * sq(*size), true, 3),
        Unlock => (11, 6, 8 * 36, false, 7),
        UnlockPickup => (11, 6, 8 * 36, false, 7),
        BlockedUnlockPickup => (11, 6, 16 * 36, false, 7),
        ObstructedMaze1 { .. } => (11, 6, 4 * 2 * 36, false, 7),
        ObstructedMazeFull { rooms_visited, .. } => (16, 16, 4 * *rooms_visited as u32 * 36, false, 7),
        DistShift { .. } => (9, 7, 4 * 9 * 7, true, 7),
        LavaGap { size } => (*size, *size, 4 * sq(*size), false, 7),
        Crossing { size, .. } => (*size, *size, 4 * sq(*size), false, 7),
        RedBlueDoors { size } => (2 * size, *size, 20 * sq(*size), false, 7),
        Fetch { size, .. } => (*size, *size, 5 * sq(*size), true, 7),
        GoToDoor { size } => (*size, *size, 4 * sq(*size), true, 7),
        PutNear { size, .. } => (*size, *size, 5 * *size as u32, true, 7),
        Memory { size, .. } => (*size, *size, 5 * sq(*size), false, 7),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_ids_parse_with_spec_sizes() {
        let c = parse("MiniGrid-KeyCorridorS10R7-v0").unwrap();
        assert_eq!((c.width, c.height, c.max_steps), (28, 64, 3000));
        let c = parse("keycorridors8r5").unwrap();
        assert_eq!((c.width, c.height, c.max_steps), (22, 36, 1920));
        let c = parse("MultiRoom-N12-S10").unwrap();
        assert_eq!(c.family, Family::MultiRoom { min_rooms: 12, max_rooms: 12, max_room_size: 10 });
        assert_eq!(c.max_steps, 240);
        let c = parse("MiniGrid-Dynamic-Obstacles-16x16-v0").unwrap();
        assert_eq!((c.max_steps, c.n_actions, c.see_through_walls), (1024, 3, true));
        assert_eq!(parse("LockedRoom").unwrap().max_steps, 190);
        assert_eq!(parse("MultiRoom-N4-S5").unwrap().max_steps, 120);
        assert_eq!(parse("MiniGrid-MultiRoom-N4-S5-v1").unwrap().max_steps, 80);
        assert_eq!(parse("PutNear-8x8-N3").unwrap().max_steps, 40);
        assert_eq!(parse("ObstructedMaze-Full").unwrap().max_steps, 3600);
    }

    #[test]
    fn every_known_id_round_trips() {
        for id in all_known_ids() {
            let c = parse(&id).unwrap_or_else(|e| panic!("{id}: {e}"));
            assert_eq!(c.id, id);
        }
    }

    #[test]
    fn bad_ids_are_errors() {
        let e = parse("KeyCoridorS8R5").unwrap_err().to_string();
        assert!(e.contains("closest known ids") && e.contains("KeyCorridor"), "{e}");
        assert!(parse("DoorKey-4x4").is_err());
        assert!(parse("MultiRoom-N100-S10").unwrap_err().to_string().contains("cannot fit"));
        assert!(parse("SimpleCrossingS10N1").is_err());
        assert!(parse("Empty-3x4").is_err());
    }
}
