//! Objects as one-byte cell codes, with lookup tables for their encoding and behaviour.
//!
//! A cell is one `u8`: `0` is an empty cell, otherwise `(type - 1) * 18 + color * 3 + state`
//! with MiniGrid's type/color/state indices. One byte per cell keeps the grid compact and turns
//! every property test of the step and the observation into a table lookup.

/// Object type indices (MiniGrid's `OBJECT_TO_IDX`).
pub mod ty {
    pub const UNSEEN: u8 = 0;
    pub const EMPTY: u8 = 1;
    pub const WALL: u8 = 2;
    pub const FLOOR: u8 = 3;
    pub const DOOR: u8 = 4;
    pub const KEY: u8 = 5;
    pub const BALL: u8 = 6;
    pub const BOX: u8 = 7;
    pub const GOAL: u8 = 8;
    pub const LAVA: u8 = 9;
    pub const AGENT: u8 = 10;
}

/// Color indices (MiniGrid's `COLOR_TO_IDX`).
pub mod color {
    pub const RED: u8 = 0;
    pub const GREEN: u8 = 1;
    pub const BLUE: u8 = 2;
    pub const PURPLE: u8 = 3;
    pub const YELLOW: u8 = 4;
    pub const GREY: u8 = 5;
}

/// Door states.
pub mod state {
    pub const OPEN: u8 = 0;
    pub const CLOSED: u8 = 1;
    pub const LOCKED: u8 = 2;
}

/// Color names by color index.
pub const COLOR_NAMES: [&str; 6] = ["red", "green", "blue", "purple", "yellow", "grey"];

/// Random color draws index this alphabetical list (MiniGrid's `COLOR_NAMES`), not the index
/// order above; the values are color indices: blue, green, grey, purple, red, yellow.
pub const SORTED_COLORS: [u8; 6] = [color::BLUE, color::GREEN, color::GREY, color::PURPLE, color::RED, color::YELLOW];

/// Type names by type index.
pub const TYPE_NAMES: [&str; 11] =
    ["unseen", "empty", "wall", "floor", "door", "key", "ball", "box", "goal", "lava", "agent"];

/// The empty cell (and "nothing" for carried objects and box contents).
pub const EMPTY: u8 = 0;
/// A grey wall.
pub const WALL: u8 = code(ty::WALL, color::GREY, 0);
/// A green goal.
pub const GOAL: u8 = code(ty::GOAL, color::GREEN, 0);
/// Lava (always red).
pub const LAVA: u8 = code(ty::LAVA, color::RED, 0);

/// Cell code of an object; `state` matters only for doors.
pub const fn code(t: u8, c: u8, s: u8) -> u8 {
    if t <= ty::EMPTY { EMPTY } else { (t - 1) * 18 + c * 3 + s }
}

/// A door of a color and state.
pub const fn door(c: u8, s: u8) -> u8 {
    code(ty::DOOR, c, s)
}

/// Cell code from a `(type, color, state)` encoding, normalised as MiniGrid's `decode` does
/// (goal is always green, lava red, only doors keep a state). `None` for invalid triples.
pub fn decode(t: u8, c: u8, s: u8) -> Option<u8> {
    if c > 5 {
        return None;
    }
    Some(match t {
        ty::UNSEEN | ty::EMPTY | ty::AGENT => EMPTY,
        ty::GOAL => GOAL,
        ty::LAVA => LAVA,
        ty::DOOR => door(
            c,
            if s == 0 {
                state::OPEN
            } else if s == 2 {
                state::LOCKED
            } else {
                state::CLOSED
            },
        ),
        ty::WALL | ty::FLOOR | ty::KEY | ty::BALL | ty::BOX => code(t, c, 0),
        _ => return None,
    })
}

const fn build_enc() -> [[u8; 3]; 256] {
    let mut t = [[0u8; 3]; 256];
    let mut i = 0;
    while i < 256 {
        let k = i as u8;
        t[i] = [k / 18 + 1, (k % 18) / 3, k % 3];
        i += 1;
    }
    t
}

/// `(type, color, state)` of each code.
pub static ENC: [[u8; 3]; 256] = build_enc();

const fn build_flags() -> [u8; 256] {
    let mut f = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let [t, _, s] = ENC[i];
        let mut v = 0;
        // Sight passes through everything except walls and doors that are not open.
        if !(t == ty::WALL || (t == ty::DOOR && s != state::OPEN)) {
            v |= SEE_THROUGH;
        }
        if t == ty::EMPTY || t == ty::FLOOR || t == ty::GOAL || t == ty::LAVA || (t == ty::DOOR && s == state::OPEN) {
            v |= OVERLAP;
        }
        if t == ty::KEY || t == ty::BALL || t == ty::BOX {
            v |= PICKUP;
        }
        f[i] = v;
        i += 1;
    }
    f
}

const SEE_THROUGH: u8 = 1;
const OVERLAP: u8 = 2;
const PICKUP: u8 = 4;
static FLAGS: [u8; 256] = build_flags();

/// Type index of a code.
#[inline]
pub fn type_of(c: u8) -> u8 {
    ENC[c as usize][0]
}
/// Color index of a code.
#[inline]
pub fn color_of(c: u8) -> u8 {
    ENC[c as usize][1]
}
/// State of a code (doors).
#[inline]
pub fn state_of(c: u8) -> u8 {
    ENC[c as usize][2]
}
/// Does sight pass through this cell?
#[inline]
pub fn see_through(c: u8) -> bool {
    FLAGS[c as usize] & SEE_THROUGH != 0
}
/// Can the agent stand on this cell?
#[inline]
pub fn can_overlap(c: u8) -> bool {
    FLAGS[c as usize] & OVERLAP != 0
}
/// Can the agent pick this object up?
#[inline]
pub fn can_pickup(c: u8) -> bool {
    FLAGS[c as usize] & PICKUP != 0
}

/// Color index from a color name (`"red"`, ...).
pub fn color_from_name(name: &str) -> Option<u8> {
    COLOR_NAMES.iter().position(|&n| n == name).map(|i| i as u8)
}
/// Type index from a type name (`"key"`, ...).
pub fn type_from_name(name: &str) -> Option<u8> {
    TYPE_NAMES.iter().position(|&n| n == name).map(|i| i as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for t in 2..=10u8 {
            for c in 0..6u8 {
                for s in 0..3u8 {
                    let k = code(t, c, s);
                    assert_eq!(ENC[k as usize], [t, c, s]);
                }
            }
        }
        assert_eq!(ENC[EMPTY as usize], [1, 0, 0]);
        assert_eq!(ENC[WALL as usize], [2, 5, 0]);
        assert_eq!(decode(8, 3, 1), Some(GOAL));
        assert_eq!(decode(4, 4, 2), Some(door(color::YELLOW, state::LOCKED)));
    }

    #[test]
    fn flags() {
        assert!(!see_through(WALL));
        assert!(!see_through(door(0, state::CLOSED)));
        assert!(see_through(door(0, state::OPEN)));
        assert!(can_overlap(door(0, state::OPEN)) && can_overlap(GOAL) && can_overlap(EMPTY));
        assert!(!can_overlap(code(ty::KEY, 0, 0)));
        assert!(can_pickup(code(ty::BOX, 1, 0)) && !can_pickup(GOAL));
    }
}
