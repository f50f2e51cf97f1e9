//! A bit-exact port of the numpy random path MiniGrid uses:
//! `Generator(PCG64(SeedSequence(seed)))` with `integers`, `shuffle` and `choice`.
//!
//! MiniGrid draws every random choice through this generator, so reproducing a Python layout from
//! its seed needs the same bits in the same order. The port follows numpy's own algorithms (as
//! transcribed into a pure-Python replica, checked against numpy 2.4, that is not part of this
//! repository): SeedSequence hashing, PCG64 XSL-RR 128/64, numpy's buffering of 32-bit halves,
//! Lemire's bounded integers and masked-rejection shuffling.

/// One logged generator call, in the format of the traces' `rng_calls`
/// (`[0, low, high, value]`, `[1, n, perm...]`, `[2, start, stop, value]`).
pub type RngCall = Vec<i64>;

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const POOL_SIZE: usize = 4;
const PCG_MULT: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// numpy's `SeedSequence(seed).generate_state(n, uint64)` for a non-negative integer seed.
pub fn seed_sequence_u64(seed: u64, n_words64: usize) -> Vec<u64> {
    // Little-endian 32-bit words of the seed; 0 is one word.
    let mut entropy = vec![seed as u32];
    if seed >> 32 != 0 {
        entropy.push((seed >> 32) as u32);
    }
    let mut hash_const = INIT_A;
    let mut hashmix = |value: u32| -> u32 {
        let mut v = value ^ hash_const;
        hash_const = hash_const.wrapping_mul(MULT_A);
        v = v.wrapping_mul(hash_const);
        v ^ (v >> 16)
    };
    let mix = |x: u32, y: u32| -> u32 {
        let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> 16)
    };
    let mut pool = [0u32; POOL_SIZE];
    for (i, p) in pool.iter_mut().enumerate() {
        *p = hashmix(entropy.get(i).copied().unwrap_or(0));
    }
    for src in 0..POOL_SIZE {
        for dst in 0..POOL_SIZE {
            if src != dst {
                let h = hashmix(pool[src]);
                pool[dst] = mix(pool[dst], h);
            }
        }
    }
    for &word in entropy.iter().skip(POOL_SIZE) {
        for dst in 0..POOL_SIZE {
            let h = hashmix(word);
            pool[dst] = mix(pool[dst], h);
        }
    }
    let mut hash_const = INIT_B;
    let words: Vec<u32> = (0..2 * n_words64)
        .map(|k| {
            let mut v = pool[k % POOL_SIZE] ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_B);
            v = v.wrapping_mul(hash_const);
            v ^ (v >> 16)
        })
        .collect();
    words.chunks_exact(2).map(|w| w[0] as u64 | (w[1] as u64) << 32).collect()
}

/// numpy's `Generator(PCG64(SeedSequence(seed)))`, restricted to the calls MiniGrid makes.
#[derive(Debug, Clone)]
pub struct NpRng {
    state: u128,
    inc: u128,
    /// numpy keeps the high half of a 64-bit draw for the next 32-bit request.
    has_u32: bool,
    buf_u32: u32,
    /// Set when `integers` was asked for an empty range (numpy raises); checked by callers.
    bad_range: Option<(i64, i64)>,
    /// Optional call log (for conformance checks against the traces' `rng_calls`).
    log: Option<Vec<RngCall>>,
}

/// numpy's bounded Lemire draw for one word type `$t` (32 or 64 bits, as numpy writes it once
/// per width): the draw of `$next` times the range's size, in the double-width `$wide`, drawn
/// again while its low word falls below `(MAX - rng) % size`; the high word is the value.
macro_rules! lemire {
    ($(#[$attr:meta])* $name:ident, $t:ty, $wide:ty, $next:ident) => {
        $(#[$attr])*
        fn $name(&mut self, rng: $t) -> $t {
            let excl = rng + 1;
            let mut m = self.$next() as $wide * excl as $wide;
            let mut leftover = m as $t;
            if leftover < excl {
                let threshold = (<$t>::MAX - rng) % excl;
                while leftover < threshold {
                    m = self.$next() as $wide * excl as $wide;
                    leftover = m as $t;
                }
            }
            (m >> <$t>::BITS) as $t
        }
    };
}

impl NpRng {
    /// The generator gymnasium's `reset(seed=seed)` builds.
    pub fn new(seed: u64) -> Self {
        let s = seed_sequence_u64(seed, 4);
        let initstate = (s[0] as u128) << 64 | s[1] as u128;
        let initseq = (s[2] as u128) << 64 | s[3] as u128;
        let mut r = NpRng { state: 0, inc: (initseq << 1) | 1, has_u32: false, buf_u32: 0, bad_range: None, log: None };
        r.step();
        r.state = r.state.wrapping_add(initstate);
        r.step();
        r
    }

    /// Raw PCG64 state `(state, inc)`, as numpy's `bit_generator.state` shows it.
    pub fn raw_state(&self) -> (u128, u128) {
        (self.state, self.inc)
    }

    /// Start (or stop) recording every call.
    pub fn set_logging(&mut self, on: bool) {
        self.log = if on { Some(Vec::new()) } else { None };
    }

    /// Detach the log (to carry it over a reseed, see [`restore_log_state`](Self::restore_log_state)).
    pub fn take_log_state(&mut self) -> Option<Vec<RngCall>> {
        self.log.take()
    }

    /// Re-attach a log detached by [`take_log_state`](Self::take_log_state).
    pub fn restore_log_state(&mut self, log: Option<Vec<RngCall>>) {
        self.log = log;
    }

    /// Take the calls recorded since the last take.
    pub fn take_log(&mut self) -> Vec<RngCall> {
        self.log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The first empty range `integers` was asked for since the last call, if any.
    pub fn take_bad_range(&mut self) -> Option<(i64, i64)> {
        self.bad_range.take()
    }

    #[inline]
    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// PCG64 XSL-RR output.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let x = ((self.state >> 64) as u64) ^ (self.state as u64);
        x.rotate_right((self.state >> 122) as u32)
    }

    /// numpy's buffered 32-bit output: low half first, high half on the next call.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        if self.has_u32 {
            self.has_u32 = false;
            return self.buf_u32;
        }
        let v = self.next_u64();
        self.has_u32 = true;
        self.buf_u32 = (v >> 32) as u32;
        v as u32
    }

    lemire!(
        /// Lemire's method on 32-bit draws; `rng` is the inclusive range, `0 < rng < 2^32 - 1`.
        #[inline]
        bounded_u32, u32, u64, next_u32
    );

    lemire!(
        /// Lemire's method on 64-bit draws; `rng` is the inclusive range, `0 < rng < 2^64 - 1`.
        bounded_u64, u64, u128, next_u64
    );

    /// `Generator.integers(low, high)` (int64, `high` exclusive). A range of one value draws
    /// nothing. An empty range returns `low` and is remembered (see [`take_bad_range`]).
    ///
    /// [`take_bad_range`]: Self::take_bad_range
    #[inline]
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        let v = if high <= low {
            self.bad_range.get_or_insert((low, high));
            low
        } else {
            let rng = high.wrapping_sub(low).wrapping_sub(1) as u64;
            let off = if rng == 0 {
                0
            } else if rng < u32::MAX as u64 {
                self.bounded_u32(rng as u32) as u64
            } else if rng == u32::MAX as u64 {
                self.next_u32() as u64
            } else if rng < u64::MAX {
                self.bounded_u64(rng)
            } else {
                self.next_u64()
            };
            low.wrapping_add(off as i64)
        };
        if let Some(log) = self.log.as_mut() {
            log.push(vec![0, low, high, v]);
        }
        v
    }

    /// `integers` for small non-negative ranges used as indices.
    #[inline]
    pub fn below(&mut self, n: usize) -> usize {
        self.integers(0, n as i64) as usize
    }

    /// Uniform in `[0, max]` by masked rejection (numpy's `random_interval`).
    fn interval(&mut self, max: u64) -> u64 {
        if max == 0 {
            return 0;
        }
        let mask = u64::MAX >> max.leading_zeros();
        if max <= u32::MAX as u64 {
            loop {
                let v = (self.next_u32() as u64) & mask;
                if v <= max {
                    return v;
                }
            }
        }
        loop {
            let v = self.next_u64() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `Generator.shuffle` of a list (Fisher-Yates from the back).
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        let mut perm: Vec<i64> = Vec::new();
        let logging = self.log.is_some();
        if logging {
            perm = (0..items.len() as i64).collect();
        }
        for i in (1..items.len()).rev() {
            let j = self.interval(i as u64) as usize;
            items.swap(i, j);
            if logging {
                perm.swap(i, j);
            }
        }
        if let Some(log) = self.log.as_mut() {
            let mut rec = vec![1, items.len() as i64];
            rec.extend(perm);
            log.push(rec);
        }
    }

    /// `Generator.choice(range(start, stop))`.
    pub fn choice_range(&mut self, start: i64, stop: i64) -> i64 {
        let logging = self.log.take();
        let v = start + self.integers(0, stop - start);
        self.log = logging;
        if let Some(log) = self.log.as_mut() {
            log.push(vec![2, start, stop, v]);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected values computed with a pure-Python replica of numpy's generator (checked against
    // numpy 2.4); the MiniGrid reference traces check the same streams end to end.
    #[test]
    fn seeding_matches_numpy() {
        let r = NpRng::new(0);
        assert_eq!(r.raw_state().0, 0x1aa1b5345996452d09585eb7a69561e3);
        assert_eq!(r.raw_state().1, 0x418ddadb3af71a82588133bc447873a9);
        let r = NpRng::new(42);
        assert_eq!(r.raw_state().0, 0xcea44f6798798f2aacbc7c9d68860ac8);
        assert_eq!(r.raw_state().1, 0xfa505436c9a8416e66caf2e28d25abff);
        // Seeds wider than 32 bits use two entropy words.
        let r = NpRng::new((1 << 32) + 5);
        assert_eq!(r.raw_state().0, 0x2931d0c6dbee79bfece8058fe085a345);
        assert_eq!(r.raw_state().1, 0x271168ffcdb9ee72bdd751b35ac873c3);
    }

    #[test]
    fn next_u64_matches_numpy() {
        let mut r = NpRng::new(1);
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(got, [9441442522235856127, 17532960557476522086, 2659275481604167885]);
        let mut r = NpRng::new((1 << 40) + 7);
        assert_eq!(r.next_u64(), 15307346044642009514);
    }

    #[test]
    fn integers_shuffle_match_numpy() {
        let mut g = NpRng::new(0);
        let a: Vec<i64> = (0..10).map(|_| g.integers(0, 10)).collect();
        assert_eq!(a, [8, 6, 5, 2, 3, 0, 0, 0, 1, 8]);
        let b: Vec<i64> = (0..5).map(|_| g.integers(-5, 1000)).collect();
        assert_eq!(b, [647, 912, 501, 604, 970]);
        let mut l: Vec<i64> = (0..10).collect();
        g.shuffle(&mut l);
        assert_eq!(l, [3, 2, 1, 8, 6, 0, 5, 4, 9, 7]);
        assert_eq!(g.integers(0, 1 << 33), 1508870291);
        assert_eq!(g.integers(3, 4), 3);
        assert_eq!(g.integers(0, 7), 0);
    }

    #[test]
    fn single_value_range_draws_nothing_and_empty_range_is_reported() {
        let mut a = NpRng::new(7);
        let mut b = NpRng::new(7);
        assert_eq!(a.integers(5, 6), 5);
        assert_eq!(a.next_u64(), b.next_u64());
        assert_eq!(a.integers(3, 3), 3);
        assert_eq!(a.take_bad_range(), Some((3, 3)));
        assert_eq!(a.take_bad_range(), None);
    }

    #[test]
    fn logging_records_calls() {
        let mut g = NpRng::new(0);
        g.set_logging(true);
        g.integers(0, 10);
        g.choice_range(3, 5);
        let mut v = [0, 1, 2];
        g.shuffle(&mut v);
        let log = g.take_log();
        assert_eq!(log[0], vec![0, 0, 10, 8]);
        assert_eq!(log[1][..3], [2, 3, 5]);
        assert_eq!(log[2][..2], [1, 3]);
        assert_eq!(log.len(), 3);
    }
}
