//! Buffers the layout generators reuse across resets, held by [`MiniGridEnv`](super::MiniGridEnv).
//!
//! A module below both `env` and `generate`, so the env can own them without naming the
//! generators.

/// A room of the RoomGrid families.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Room {
    pub(super) top: (i32, i32),
    pub(super) size: (i32, i32),
    pub(super) door_pos: [(i32, i32); 4],
    pub(super) neighbor: [Option<usize>; 4],
    /// A door (or a removed wall) on each side: both count as connections.
    pub(super) doors: [bool; 4],
    pub(super) locked: bool,
}

/// A room of MultiRoom's chain.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ChainRoom {
    pub top: (i32, i32),
    pub size: (i32, i32),
    pub entry: (i32, i32),
}

/// Buffers reused across resets, so generating a layout does not allocate once warm.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    pub(super) rooms: Vec<Room>,
    pub(super) rg: (i32, i32, i32),
    pub(super) chain_best: Vec<ChainRoom>,
    pub(super) chain_cur: Vec<ChainRoom>,
    pub(super) placed: Vec<(i32, i32)>,
    pub(super) kinds: Vec<(u8, u8)>,
    pub(super) seen: Vec<bool>,
    pub(super) stack: Vec<usize>,
    /// Outer attempts of the last MultiRoom generation.
    pub multiroom_attempts: u64,
}
