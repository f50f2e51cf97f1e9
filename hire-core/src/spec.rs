//! The spec language that names a run's intrinsic reward.
//!
//! ```text
//! spec    := "extrinsic" | "none" | family | expr
//! family  := "HIRE-" strategy n          HIRE-C3 = C(N,R,I): strategy over the first n paper rewards
//! expr    := strategy "(" member ("," member)* ")" | reward
//! member  := [number "*"] expr           weights only inside Summation
//! ```
//! Names are case-insensitive; rewards and strategies are given by code (`N`, `C`) or full name
//! (`ngu`, `cycle`). Nesting fuses bottom-up: `S(C(N,R), I)`.

use std::fmt;

use crate::error::{Error, Result};
use crate::fusion::FusionEntry;
use crate::registry::{self, closest, quote};

/// A parsed, resolved spec. Reward names are the registry's canonical names; strategies their codes.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    /// No intrinsic reward.
    Extrinsic,
    /// One reward module (registry name).
    Reward(String),
    /// A fusion (registry code) over members.
    Fuse { strategy: String, members: Vec<Member> },
}

/// A fused member and its Summation weight (1.0 unless given).
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub weight: f32,
    pub spec: Spec,
}

impl Spec {
    /// Parse against the link-time registry.
    pub fn parse(input: &str) -> Result<Spec> {
        Parser::new(input).parse_top()
    }

    /// Every reward module the spec uses, in order of appearance.
    pub fn rewards(&self) -> Vec<&str> {
        let mut out = Vec::new();
        self.collect(&mut out);
        out
    }

    fn collect<'a>(&'a self, out: &mut Vec<&'a str>) {
        match self {
            Spec::Extrinsic => {}
            Spec::Reward(r) => out.push(r),
            Spec::Fuse { members, .. } => members.iter().for_each(|m| m.spec.collect(out)),
        }
    }

    /// Number of reward modules.
    pub fn arity(&self) -> usize {
        self.rewards().len()
    }

    /// The top-level strategy code, if any.
    pub fn strategy(&self) -> Option<&str> {
        match self {
            Spec::Fuse { strategy, .. } => Some(strategy),
            _ => None,
        }
    }

    /// A name usable as a directory (`C(N,R,I)` -> `C(N,R,I)`, `*` -> `x`, no spaces or slashes).
    pub fn dir_name(&self) -> String {
        self.to_string().replace('*', "x").replace(['/', ' '], "_")
    }
}

fn reward_label(name: &str) -> String {
    match registry::find_reward(name) {
        Some(e) => e.code.unwrap_or(e.name).to_string(),
        None => name.to_string(),
    }
}

impl fmt::Display for Spec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Spec::Extrinsic => write!(f, "extrinsic"),
            Spec::Reward(r) => write!(f, "{}", reward_label(r)),
            Spec::Fuse { strategy, members } => {
                let weighted = members.iter().any(|m| m.weight != 1.0);
                write!(f, "{strategy}(")?;
                for (i, m) in members.iter().enumerate() {
                    if i > 0 {
                        write!(f, ",")?;
                    }
                    if weighted {
                        write!(f, "{}*", m.weight)?;
                    }
                    write!(f, "{}", m.spec)?;
                }
                write!(f, ")")
            }
        }
    }
}

/// A paper family name `HIRE-<T><n>`: strategy `T` over the first `n` paper rewards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Family {
    /// The strategy letter as written (`c` in `hire-c3`); not yet checked against the registry.
    pub strategy: char,
    /// The number of paper rewards.
    pub n: usize,
}

impl Family {
    /// The registered fusion the strategy letter names, if any.
    pub fn fusion(&self) -> Option<&'static FusionEntry> {
        registry::find_fusion(self.strategy.encode_utf8(&mut [0; 4]))
    }
}

/// `HIRE-<T><n>` as its [`Family`], if `s` is a family name: `HIRE-` in any case, one ASCII
/// letter, one or more ASCII digits that fit a `usize`, surrounding whitespace ignored. Syntax
/// only: the letter is not looked up (see [`Family::fusion`]) and `n` is not checked against the
/// registered rewards. The one family-name parser: [`Spec::parse`], `hire spec --candidates`,
/// `hire sweep --specs` and the report's categories all read families through it.
pub fn parse_family(s: &str) -> Option<Family> {
    let t = s.trim();
    let rest = t.get(..5).filter(|p| p.eq_ignore_ascii_case("hire-")).and(t.get(5..))?;
    let mut chars = rest.chars();
    let strategy = chars.next().filter(char::is_ascii_alphabetic)?;
    let digits = chars.as_str();
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(Family { strategy, n: digits.parse().ok()? })
}

/// The rewards of the paper's order (N, R, I, E) that are registered, as canonical names.
pub fn paper_rewards() -> Vec<&'static str> {
    registry::rewards().into_iter().filter(|r| r.paper_order.is_some()).map(|r| r.name).collect()
}

/// The paper's candidate table for a strategy and `n` (Table "sum candidates"): every `n`-subset of
/// `rewards` in their given order. `n = 0` is extrinsic only, `n = 1` the single rewards.
pub fn candidates(strategy: &str, n: usize, rewards: &[&str]) -> Vec<Spec> {
    if n == 0 {
        return vec![Spec::Extrinsic];
    }
    let mut out = Vec::new();
    let mut idx: Vec<usize> = (0..n).collect();
    if n > rewards.len() {
        return out;
    }
    loop {
        let members: Vec<Member> =
            idx.iter().map(|&i| Member { weight: 1.0, spec: Spec::Reward(rewards[i].to_string()) }).collect();
        out.push(if n == 1 {
            members.into_iter().next().map(|m| m.spec).unwrap_or(Spec::Extrinsic)
        } else {
            Spec::Fuse { strategy: strategy.to_string(), members }
        });
        // Next combination in lexicographic order.
        let mut k = n;
        while k > 0 && idx[k - 1] == rewards.len() - n + k - 1 {
            k -= 1;
        }
        if k == 0 {
            return out;
        }
        idx[k - 1] += 1;
        for j in k..n {
            idx[j] = idx[j - 1] + 1;
        }
    }
}

/// Deepest nesting of strategy calls accepted (deeper input is an error, not a stack overflow).
pub const MAX_NESTING: usize = 32;

struct Parser<'a> {
    src: &'a str,
    pos: usize,
    depth: usize,
}

impl<'a> Parser<'a> {
    fn new(src: &'a str) -> Self {
        Self { src, pos: 0, depth: 0 }
    }

    fn err(&self, pos: usize, message: impl Into<String>) -> Error {
        let message = message.into();
        // The caret sits under the character count, not the byte offset.
        let col = self.src[..pos.min(self.src.len())].chars().count();
        Error::Spec { caret: format!("  {}\n  {}^", self.src, " ".repeat(col)), message, pos }
    }

    fn skip_ws(&mut self) {
        while let Some(c) = self.peek() {
            if c.is_whitespace() {
                self.pos += c.len_utf8();
            } else {
                break;
            }
        }
    }

    fn peek(&self) -> Option<char> {
        self.src[self.pos..].chars().next()
    }

    fn ident(&mut self) -> Option<(usize, &'a str)> {
        self.skip_ws();
        let start = self.pos;
        while let Some(c) = self.peek() {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' {
                self.pos += 1;
            } else {
                break;
            }
        }
        (self.pos > start).then(|| (start, &self.src[start..self.pos]))
    }

    fn parse_top(&mut self) -> Result<Spec> {
        let trimmed = self.src.trim();
        if trimmed.is_empty() {
            return Err(self.err(0, "empty spec; try `C(N,R,I)`, `HIRE-S2`, `re3` or `extrinsic`"));
        }
        if trimmed.eq_ignore_ascii_case("extrinsic") || trimmed.eq_ignore_ascii_case("none") {
            return Ok(Spec::Extrinsic);
        }
        if let Some(prefix) = trimmed.get(..5)
            && trimmed.len() > 5
            && prefix.eq_ignore_ascii_case("hire-")
        {
            let start = self.src.find(trimmed).unwrap_or(0);
            return match parse_family(trimmed) {
                Some(family) => self.resolve_family(family, start + 5),
                None => Err(self.family_error(&trimmed[5..], start + 5)),
            };
        }
        let spec = self.parse_expr()?;
        self.skip_ws();
        if self.pos < self.src.len() {
            let c = self.peek().unwrap_or(' ');
            let msg = if c == ')' {
                "unbalanced `)`: no `(` opens it".to_string()
            } else {
                format!("unexpected `{c}` after the end of the spec")
            };
            return Err(self.err(self.pos, msg));
        }
        Ok(spec)
    }

    /// A well-formed family name into its spec: the strategy must be registered and `n` at most
    /// the number of paper rewards. `at` is the byte offset of the strategy letter.
    fn resolve_family(&self, family: Family, at: usize) -> Result<Spec> {
        let Family { strategy, n } = family;
        let fusion = family.fusion().ok_or_else(|| self.unknown_strategy(&strategy.to_string(), at))?;
        let paper = paper_rewards();
        if n > paper.len() {
            return Err(self.err(
                at + strategy.len_utf8(),
                format!(
                    "HIRE-{}{n} asks for {n} rewards but only {} paper rewards are registered",
                    fusion.code,
                    paper.len()
                ),
            ));
        }
        Ok(match n {
            0 => Spec::Extrinsic,
            1 => Spec::Reward(paper[0].to_string()),
            _ => Spec::Fuse {
                strategy: fusion.code.to_string(),
                members: paper[..n].iter().map(|r| Member { weight: 1.0, spec: Spec::Reward(r.to_string()) }).collect(),
            },
        })
    }

    /// Why `HIRE-<rest>` (which [`parse_family`] refused) is not a family name; `at` is the byte
    /// offset of `rest`.
    fn family_error(&self, rest: &str, at: usize) -> Error {
        let letter: String = rest.chars().next().map(|c| c.to_string()).unwrap_or_default();
        match registry::find_fusion(&letter) {
            None => self.unknown_strategy(&letter, at),
            Some(fusion) => self.err(
                at + letter.len(),
                format!("`HIRE-{letter}` needs a number of rewards, e.g. `HIRE-{}3`", fusion.code),
            ),
        }
    }

    fn unknown_strategy(&self, name: &str, at: usize) -> Error {
        let codes: Vec<&str> = registry::fusions().iter().flat_map(|f| [f.code, f.name]).collect();
        let near = closest(name, codes.iter().copied(), 2);
        self.err(at, format!("unknown fusion strategy `{name}`; did you mean {}? (S, P, C, M)", quote(&near)))
    }

    fn parse_expr(&mut self) -> Result<Spec> {
        self.skip_ws();
        let Some((start, name)) = self.ident() else {
            let msg = match self.peek() {
                None => "expected a reward or a strategy call here, found the end".to_string(),
                Some(')') => "unbalanced `)` or empty member".to_string(),
                Some(c) => format!("expected a reward or a strategy call, found `{c}`"),
            };
            return Err(self.err(self.pos, msg));
        };
        self.skip_ws();
        if self.peek() == Some('(') {
            let fusion = registry::find_fusion(name).ok_or_else(|| self.unknown_strategy(name, start))?;
            let open = self.pos;
            if self.depth >= MAX_NESTING {
                return Err(self.err(open, format!("strategy calls nest deeper than {MAX_NESTING} levels")));
            }
            self.depth += 1;
            self.pos += 1;
            let mut members: Vec<Member> = Vec::new();
            let mut member_pos: Vec<usize> = Vec::new();
            self.skip_ws();
            if self.peek() == Some(')') {
                return Err(self.err(open, format!("empty call `{}()`: give at least one reward", fusion.code)));
            }
            loop {
                self.skip_ws();
                let mpos = self.pos;
                let weight = self.parse_weight()?;
                if let Some((wpos, _)) = weight
                    && !fusion.takes_weights
                {
                    return Err(self.err(
                        wpos,
                        format!(
                            "weights are only allowed in Summation `S(...)`, not in `{}` ({})",
                            fusion.code, fusion.name
                        ),
                    ));
                }
                let spec = self.parse_expr()?;
                members.push(Member { weight: weight.map(|w| w.1).unwrap_or(1.0), spec });
                member_pos.push(mpos);
                self.skip_ws();
                match self.peek() {
                    Some(',') => self.pos += 1,
                    Some(')') => {
                        self.pos += 1;
                        break;
                    }
                    None => return Err(self.err(open, "unbalanced `(`: missing `)`")),
                    Some(c) => return Err(self.err(self.pos, format!("expected `,` or `)`, found `{c}`"))),
                }
            }
            self.depth -= 1;
            // A reward twice in one call is a mistake (it would only re-weight itself).
            for (i, m) in members.iter().enumerate() {
                if let Spec::Reward(r) = &m.spec
                    && members[..i].iter().any(|o| o.spec == m.spec)
                {
                    return Err(
                        self.err(member_pos[i], format!("reward `{r}` appears twice in one `{}` call", fusion.code))
                    );
                }
            }
            Ok(Spec::Fuse { strategy: fusion.code.to_string(), members })
        } else {
            if name.eq_ignore_ascii_case("extrinsic") || name.eq_ignore_ascii_case("none") {
                return Err(self.err(start, "`extrinsic` cannot be fused; use it alone"));
            }
            match registry::find_reward(name) {
                Some(e) => Ok(Spec::Reward(e.name.to_string())),
                None => {
                    let names: Vec<&str> = registry::rewards().iter().flat_map(|r| [r.name]).collect();
                    let near = closest(name, names.iter().copied(), 2);
                    Err(self.err(
                        start,
                        format!("unknown reward `{name}`; did you mean {}? (`hire list rewards`)", quote(&near)),
                    ))
                }
            }
        }
    }

    /// An optional `number *` prefix; returns (position, weight).
    fn parse_weight(&mut self) -> Result<Option<(usize, f32)>> {
        self.skip_ws();
        let start = self.pos;
        let bytes = self.src.as_bytes();
        let mut end = start;
        while end < bytes.len()
            && (bytes[end].is_ascii_digit()
                || bytes[end] == b'.'
                || bytes[end] == b'e'
                || bytes[end] == b'-'
                || bytes[end] == b'+')
        {
            end += 1;
        }
        if end == start || !bytes[start].is_ascii_digit() && bytes[start] != b'.' {
            return Ok(None);
        }
        let mut after = end;
        while after < bytes.len() && (bytes[after] as char).is_whitespace() {
            after += 1;
        }
        if after >= bytes.len() || bytes[after] != b'*' {
            return Err(self.err(start, "a weight must be followed by `*` and a reward, e.g. `0.7*N`"));
        }
        let w: f32 = self.src[start..end]
            .parse()
            .map_err(|_| self.err(start, format!("`{}` is not a number", &self.src[start..end])))?;
        if !w.is_finite() || w < 0.0 {
            return Err(self.err(start, format!("weight `{w}` must be finite and non-negative")));
        }
        self.pos = after + 1;
        Ok(Some((start, w)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fusion::{Fusion, FusionEntry};
    use crate::reward::{IntrinsicReward, RewardContext, RewardEntry};

    fn no_build(_: &RewardContext, _: &serde_json::Value) -> Result<Box<dyn IntrinsicReward>> {
        Err(Error::Invalid("test entry".into()))
    }
    fn no_fusion() -> Box<dyn Fusion> {
        unreachable!("test entry")
    }
    macro_rules! test_reward {
        ($name:expr, $code:expr, $order:expr) => {
            inventory::submit! { RewardEntry { name: $name, code: $code, display: $name, summary: "test", crate_name: "hire-core-tests", paper_order: $order, default_config: || serde_json::json!({}), build: no_build } }
        };
    }
    test_reward!("ngu", Some("N"), Some(0));
    test_reward!("re3", Some("R"), Some(1));
    test_reward!("icm", Some("I"), Some(2));
    test_reward!("e3b", Some("E"), Some(3));
    test_reward!("rnd", None, None);
    macro_rules! test_fusion {
        ($code:expr, $name:expr, $w:expr) => {
            inventory::submit! { FusionEntry { code: $code, name: $name, summary: "test", crate_name: "hire-core-tests", takes_weights: $w, build: no_fusion } }
        };
    }
    test_fusion!("S", "summation", true);
    test_fusion!("P", "product", false);
    test_fusion!("C", "cycle", false);
    test_fusion!("M", "maximum", false);

    fn r(n: &str) -> Member {
        Member { weight: 1.0, spec: Spec::Reward(n.into()) }
    }

    #[test]
    fn parses_codes_and_names_case_insensitively() {
        let a = Spec::parse("C(N,R,I)").unwrap();
        let b = Spec::parse(" cycle( ngu , Re3, icm ) ").unwrap();
        assert_eq!(a, b);
        assert_eq!(a, Spec::Fuse { strategy: "C".into(), members: vec![r("ngu"), r("re3"), r("icm")] });
        assert_eq!(a.to_string(), "C(N,R,I)");
        assert_eq!(Spec::parse("M(NGU, E3B)").unwrap().to_string(), "M(N,E)");
        assert_eq!(Spec::parse("c(n,rnd)").unwrap().to_string(), "C(N,rnd)");
    }

    #[test]
    fn weights_nesting_and_round_trip() {
        let s = Spec::parse("S(0.7*N, 0.3 * R)").unwrap();
        assert_eq!(s.to_string(), "S(0.7*N,0.3*R)");
        let Spec::Fuse { members, .. } = &s else { panic!() };
        assert_eq!(members[0].weight, 0.7);
        let nested = Spec::parse("S(C(N,R), I)").unwrap();
        assert_eq!(nested.to_string(), "S(C(N,R),I)");
        assert_eq!(nested.rewards(), vec!["ngu", "re3", "icm"]);
        for text in ["C(N,R,I)", "S(0.7*N,0.3*R)", "S(C(N,R),I)", "P(E,rnd)", "R", "extrinsic", "M(S(2*N,R),C(I,E))"] {
            let p = Spec::parse(text).unwrap();
            assert_eq!(Spec::parse(&p.to_string()).unwrap(), p, "{text}");
        }
    }

    #[test]
    fn hire_family_names() {
        assert_eq!(Spec::parse("HIRE-C3").unwrap().to_string(), "C(N,R,I)");
        assert_eq!(Spec::parse("hire-s2").unwrap().to_string(), "S(N,R)");
        assert_eq!(Spec::parse("HIRE-M4").unwrap().to_string(), "M(N,R,I,E)");
        assert_eq!(Spec::parse("HIRE-P0").unwrap(), Spec::Extrinsic);
        assert_eq!(Spec::parse("HIRE-C1").unwrap(), Spec::Reward("ngu".into()));
        assert!(Spec::parse("HIRE-C5").unwrap_err().to_string().contains("only 4"));
        assert!(Spec::parse("HIRE-X2").unwrap_err().to_string().contains("unknown fusion strategy"));
        assert!(Spec::parse("HIRE-é3").unwrap_err().to_string().contains("unknown fusion strategy"));
        assert!(Spec::parse("HIRE-C").unwrap_err().to_string().contains("needs a number"));
        assert!(Spec::parse("HIRE-Cx").unwrap_err().to_string().contains("needs a number"));
    }

    #[test]
    fn parse_family_is_syntax_only() {
        let f = |strategy, n| Some(Family { strategy, n });
        assert_eq!(parse_family("HIRE-C3"), f('C', 3));
        assert_eq!(parse_family("  hire-s2 "), f('s', 2));
        assert_eq!(parse_family("HiRe-M10"), f('M', 10));
        assert_eq!(parse_family("HIRE-P0"), f('P', 0));
        // Unregistered letters and too many rewards are well-formed names; callers check them.
        assert_eq!(parse_family("HIRE-X2"), f('X', 2));
        assert_eq!(parse_family("HIRE-C9"), f('C', 9));
        for bad in [
            "",
            "HIRE-",
            "HIRE-C",
            "HIRE-3",
            "HIRE-CC3",
            "HIRE-C3x",
            "HIRE-C+3",
            "HIRE-C 3",
            "HIRE--C3",
            "HIRE-é3",
            "HIRE-C٣",
            "HIRÉ-C3",
            "HIRE C3",
            "C(N,R)",
            "HIRE-C99999999999999999999999",
            "xHIRE-C3",
        ] {
            assert_eq!(parse_family(bad), None, "{bad:?}");
        }
        assert_eq!(f('c', 2).unwrap().fusion().map(|e| e.code), Some("C"));
        assert!(f('X', 2).unwrap().fusion().is_none());
    }

    #[test]
    fn bare_rewards_and_extrinsic() {
        assert_eq!(Spec::parse("R").unwrap(), Spec::Reward("re3".into()));
        assert_eq!(Spec::parse("re3").unwrap(), Spec::Reward("re3".into()));
        assert_eq!(Spec::parse("none").unwrap(), Spec::Extrinsic);
        assert_eq!(Spec::parse("Extrinsic").unwrap(), Spec::Extrinsic);
    }

    fn caret_col(e: &Error) -> usize {
        let s = e.to_string();
        let last = s.lines().last().unwrap();
        last.find('^').unwrap() - 2
    }

    #[test]
    fn errors_point_at_the_problem() {
        let e = Spec::parse("C(N,R").unwrap_err();
        assert!(e.to_string().contains("missing `)`"), "{e}");
        let e = Spec::parse("C(N,R))").unwrap_err();
        assert!(e.to_string().contains("unbalanced `)`"), "{e}");
        assert_eq!(caret_col(&e), 6);
        let e = Spec::parse("C(N,icn)").unwrap_err();
        assert!(e.to_string().contains("did you mean `icm`"), "{e}");
        assert_eq!(caret_col(&e), 4);
        let e = Spec::parse("X(N,R)").unwrap_err();
        assert!(e.to_string().contains("unknown fusion strategy `X`"), "{e}");
        let e = Spec::parse("C(0.5*N,R)").unwrap_err();
        assert!(e.to_string().contains("only allowed in Summation"), "{e}");
        assert_eq!(caret_col(&e), 2);
        let e = Spec::parse("S(N,R,N)").unwrap_err();
        assert!(e.to_string().contains("appears twice"), "{e}");
        assert_eq!(caret_col(&e), 6);
        let e = Spec::parse("M()").unwrap_err();
        assert!(e.to_string().contains("empty call"), "{e}");
        assert!(Spec::parse("").is_err());
        assert!(Spec::parse("S(0.5 N)").unwrap_err().to_string().contains("followed by `*`"));
        // Every message is one line followed by the two caret lines.
        assert_eq!(e.to_string().lines().count(), 3);
    }

    #[test]
    fn multi_byte_input_and_deep_nesting_are_errors_not_panics() {
        for bad in ["abcdé", "hireé", "HIRE-é", "hire-é3", "ééééé", "S(0.5*é)", "C(N,é)", "é(N)"] {
            assert!(Spec::parse(bad).is_err(), "{bad}");
        }
        let deep = format!("{}N{}", "S(".repeat(10_000), ")".repeat(10_000));
        assert!(Spec::parse(&deep).unwrap_err().to_string().contains("nest deeper"));
        let ok = format!("{}N{}", "S(".repeat(MAX_NESTING), ")".repeat(MAX_NESTING));
        assert!(Spec::parse(&ok).is_ok());
    }

    #[test]
    fn candidate_table_matches_the_paper_counts() {
        let rw = paper_rewards();
        assert_eq!(rw, vec!["ngu", "re3", "icm", "e3b"]);
        let counts: Vec<usize> = (0..=4).map(|n| candidates("S", n, &rw).len()).collect();
        assert_eq!(counts, vec![1, 4, 6, 4, 1]);
        let pairs: Vec<String> = candidates("C", 2, &rw).iter().map(|s| s.to_string()).collect();
        assert_eq!(pairs, vec!["C(N,R)", "C(N,I)", "C(N,E)", "C(R,I)", "C(R,E)", "C(I,E)"]);
        assert!(candidates("C", 5, &rw).is_empty());
    }
}
