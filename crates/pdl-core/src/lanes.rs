//! Numbers that are one trajectory's or several trajectories' at once (docs/model.md §13).
//!
//! [`Real`] is what the physics' smooth laws are written over: `f64` for one trajectory, and
//! [`Lanes<L>`] for `L` independent trajectories side by side, one per lane of a vector register.
//! The same generic code is the scalar law and the lane law, so the two cannot drift apart, and
//! because every lane operation is the IEEE operation of `f64` on that lane (no fused
//! multiply-add, no reassociation), a lane's result is the scalar result to the bit.
//!
//! A branch of the scalar law on a value becomes a [`Real::select`] between both sides; where one
//! side is much dearer and usually not taken, the law asks [`Real::any`] first, so the scalar
//! path keeps its early return and lanes pay only when a lane needs it.
//!
//! `Lanes<L>` is a plain array whose operations are loops over the lanes: inlined into a function
//! compiled for AVX2 or AVX-512 ([`dispatch`]), they become one vector instruction each.

// Lane by lane, an index loop over several arrays is the clearest form of each operation, and
// it is what the vectoriser turns into one instruction.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// A scalar, or a vector of independent scalars, with the arithmetic the physics needs.
pub trait Real:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// A comparison's result, lane by lane.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;
    /// Number of lanes.
    const LANES: usize;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Lane `l` from `f(l)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// `√x`, correctly rounded (IEEE), lane by lane.
    fn sqrt(self) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `f64::max` lane by lane (the other operand where one is NaN).
    fn max(self, o: Self) -> Self;
    /// `f64::min` lane by lane.
    fn min(self, o: Self) -> Self;
    /// `f(x)` lane by lane, one scalar call each: for the transcendental functions (`tanh`),
    /// which have no vector instruction.
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    /// `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// `self <= o`.
    fn le(self, o: Self) -> Self::Mask;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// `self == o`.
    fn eq(self, o: Self) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// Whether every lane of `m` is set.
    fn all(m: Self::Mask) -> bool;
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }
}

/// `L` independent `f64`s, one per lane.
#[derive(Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const L: usize>(pub [f64; L]);

/// `L` independent booleans: a [`Lanes`] comparison, each lane all ones (set) or all zeros, as
/// the vector unit's compare writes it, so compares, `&`, `|` and [`Real::select`] stay in vector
/// registers. As an array of `bool` each was a conversion to bytes and back (6.5 % of a Rodas4
/// study's profile; the lane functions' code is 18 % smaller without it).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(transparent)]
pub struct LaneMask<const L: usize>([u64; L]);

impl<const L: usize> LaneMask<L> {
    /// Lane `l` set where `set[l]`.
    #[inline(always)]
    pub fn from_bools(set: [bool; L]) -> Self {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(set[l]);
        }
        LaneMask(m)
    }

    /// Whether lane `l` is set.
    #[inline(always)]
    pub fn lane(self, l: usize) -> bool {
        self.0[l] != 0
    }
}

/// A mask lane's bits for `set`.
#[inline(always)]
fn bits(set: bool) -> u64 {
    if set { u64::MAX } else { 0 }
}

impl<const L: usize> std::fmt::Debug for Lanes<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl<const L: usize> Default for Lanes<L> {
    #[inline(always)]
    fn default() -> Self {
        Lanes([0.0; L])
    }
}

/// `Lanes op Lanes` and `Lanes op f64`, lane by lane.
macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $opa:tt, $tra:ident, $fa:ident) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, o: Self) -> Self {
                for l in 0..L {
                    self.0[l] $opa o.0[l];
                }
                self
            }
        }
        impl<const L: usize> $tr<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, o: f64) -> Self {
                for l in 0..L {
                    self.0[l] $opa o;
                }
                self
            }
        }
        impl<const L: usize> $tra for Lanes<L> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, +, +=, AddAssign, add_assign);
lane_op!(Sub, sub, -, -=, SubAssign, sub_assign);
lane_op!(Mul, mul, *, *=, MulAssign, mul_assign);

impl<const L: usize> Div for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn div(mut self, o: Self) -> Self {
        for l in 0..L {
            self.0[l] /= o.0[l];
        }
        self
    }
}

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        for l in 0..L {
            self.0[l] = -self.0[l];
        }
        self
    }
}

impl<const L: usize> BitAnd for LaneMask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitand(mut self, o: Self) -> Self {
        for l in 0..L {
            self.0[l] &= o.0[l];
        }
        self
    }
}

impl<const L: usize> BitOr for LaneMask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitor(mut self, o: Self) -> Self {
        for l in 0..L {
            self.0[l] |= o.0[l];
        }
        self
    }
}

impl<const L: usize> Not for LaneMask<L> {
    type Output = Self;
    #[inline(always)]
    fn not(mut self) -> Self {
        for l in 0..L {
            self.0[l] = !self.0[l];
        }
        self
    }
}

impl<const L: usize> Real for Lanes<L> {
    type Mask = LaneMask<L>;
    const LANES: usize = L;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; L])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(each_lane(f))
    }
    #[inline(always)]
    fn sqrt(mut self) -> Self {
        for l in 0..L {
            self.0[l] = self.0[l].sqrt();
        }
        self
    }
    #[inline(always)]
    fn abs(mut self) -> Self {
        for l in 0..L {
            self.0[l] = self.0[l].abs();
        }
        self
    }
    #[inline(always)]
    fn max(mut self, o: Self) -> Self {
        for l in 0..L {
            self.0[l] = self.0[l].max(o.0[l]);
        }
        self
    }
    #[inline(always)]
    fn min(mut self, o: Self) -> Self {
        for l in 0..L {
            self.0[l] = self.0[l].min(o.0[l]);
        }
        self
    }
    #[inline(always)]
    fn map(mut self, f: impl Fn(f64) -> f64) -> Self {
        for l in 0..L {
            self.0[l] = f(self.0[l]);
        }
        self
    }
    #[inline(always)]
    fn lt(self, o: Self) -> LaneMask<L> {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(self.0[l] < o.0[l]);
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn le(self, o: Self) -> LaneMask<L> {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(self.0[l] <= o.0[l]);
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> LaneMask<L> {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(self.0[l] > o.0[l]);
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> LaneMask<L> {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(self.0[l] >= o.0[l]);
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> LaneMask<L> {
        let mut m = [0u64; L];
        for l in 0..L {
            m[l] = bits(self.0[l] == o.0[l]);
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn select(m: LaneMask<L>, mut a: Self, b: Self) -> Self {
        for l in 0..L {
            // Bitwise, as the vector unit blends: the bits of `a` or of `b`, never a sum.
            a.0[l] = f64::from_bits((a.0[l].to_bits() & m.0[l]) | (b.0[l].to_bits() & !m.0[l]));
        }
        a
    }
    #[inline(always)]
    fn any(m: LaneMask<L>) -> bool {
        let mut or = 0;
        for l in 0..L {
            or |= m.0[l];
        }
        or != 0
    }
    #[inline(always)]
    fn all(m: LaneMask<L>) -> bool {
        let mut and = u64::MAX;
        for l in 0..L {
            and &= m.0[l];
        }
        and != 0
    }
}

/// `[f(0), f(1), …, f(L − 1)]`, one value per lane, as a loop: `std::array::from_fn` was left
/// as an out-of-line `core::array::try_from_fn` call inside the vector unit's loop (gathering
/// each lane's mode and input windows every attempt was 1.8 % of a Rodas4 study that way).
#[inline(always)]
pub(crate) fn each_lane<T: Copy, const L: usize>(mut f: impl FnMut(usize) -> T) -> [T; L] {
    const { assert!(L > 0, "lanes come one or more at a time") };
    let mut out = [f(0); L];
    for l in 1..L {
        out[l] = f(l);
    }
    out
}

/// The vector unit [`dispatch`] runs lane code on, widest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F, VL, DQ, BW, CD): eight `f64` lanes in a register. Dispatched to only in a
    /// build with the `avx512` feature (docs/model.md §13).
    Avx512,
    /// AVX2 with FMA: four `f64` lanes (FMA is not used: it would round differently from the
    /// scalar path).
    Avx2,
    /// The baseline of the target (SSE2 on x86-64): two `f64` lanes.
    Baseline,
}

impl Isa {
    /// The name reports and benches print (`avx512`, `avx2`, `sse2`).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => {
                if cfg!(target_arch = "x86_64") {
                    "sse2"
                } else {
                    "baseline"
                }
            }
        }
    }

    /// The lane width that fills one register of this unit with `f64`s.
    pub fn natural_lanes(self) -> usize {
        match self {
            Isa::Avx512 => 8,
            Isa::Avx2 => 4,
            Isa::Baseline => 2,
        }
    }
}

/// The widest vector unit [`dispatch`] runs lane code on for this CPU and this build, detected
/// at run time (the standard library caches the CPU's features). AVX-512 is a candidate only in
/// a build with the `avx512` feature (docs/model.md §13).
pub fn detected_isa() -> Isa {
    #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
    if pulp::x86::V4::try_new().is_some() {
        return Isa::Avx512;
    }
    #[cfg(target_arch = "x86_64")]
    if pulp::x86::V3::try_new().is_some() {
        return Isa::Avx2;
    }
    Isa::Baseline
}

/// Run `op` compiled for the widest vector unit the CPU has: a binary built for the baseline
/// target (a wheel, `cargo install`) still runs its lane code on AVX2 (or AVX-512, with the
/// `avx512` feature). Only code that `op`'s `with_simd` inlines (`#[inline(always)]` down to the
/// lane arithmetic) is compiled that way, once per unit this function can pick, so a unit left
/// out of the build costs no compile time. `force` picks a narrower unit, for benches and tests;
/// one wider than the CPU or the build has is not taken, the detected one is.
///
/// Written out rather than through `pulp::Arch::dispatch`, which compiles `op` for every unit
/// `pulp`'s features name, and another crate in a build may turn on `pulp`'s AVX-512.
#[inline(always)]
pub fn dispatch<Op: pulp::WithSimd>(force: Option<Isa>, op: Op) -> Op::Output {
    use pulp::Simd;
    #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
    if matches!(force, None | Some(Isa::Avx512)) {
        if let Some(simd) = pulp::x86::V4::try_new() {
            return Simd::vectorize(simd, op);
        }
    }
    #[cfg(target_arch = "x86_64")]
    if force != Some(Isa::Baseline) {
        if let Some(simd) = pulp::x86::V3::try_new() {
            return Simd::vectorize(simd, op);
        }
    }
    Simd::vectorize(pulp::Scalar::new(), op)
}

/// The unit [`dispatch`] runs lane code on, given `force`, on this CPU and build: read back from
/// the `pulp` type it hands the code, so a report of it cannot drift from the rule.
pub fn dispatched_isa(force: Option<Isa>) -> Isa {
    struct Probe;
    impl pulp::WithSimd for Probe {
        type Output = Isa;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) -> Isa {
            #[cfg(target_arch = "x86_64")]
            {
                use std::any::TypeId;
                #[cfg(feature = "avx512")]
                if TypeId::of::<S>() == TypeId::of::<pulp::x86::V4>() {
                    return Isa::Avx512;
                }
                if TypeId::of::<S>() == TypeId::of::<pulp::x86::V3>() {
                    return Isa::Avx2;
                }
            }
            Isa::Baseline
        }
    }
    dispatch(force, Probe)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What [`dispatch`] picks agrees with what [`detected_isa`] detects, and a unit asked for
    /// is taken only where the CPU has it: the baseline always, AVX2 only on a CPU with it.
    #[test]
    fn the_dispatched_unit_is_the_detected_one_or_the_narrower_asked_for() {
        let detected = detected_isa();
        assert_eq!(dispatched_isa(None), detected);
        assert_eq!(dispatched_isa(Some(Isa::Baseline)), Isa::Baseline);
        let avx2 = if detected == Isa::Baseline {
            Isa::Baseline
        } else {
            Isa::Avx2
        };
        assert_eq!(dispatched_isa(Some(Isa::Avx2)), avx2);
        // pulp's AVX2 level needs more than AVX2 and FMA, so only this way round.
        #[cfg(target_arch = "x86_64")]
        if detected != Isa::Baseline {
            assert!(std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"));
        }
    }

    /// [`dispatch`] of a closure, for code whose speed does not matter (a closure is not always
    /// inlined into the vector unit's function, so it may run on the baseline).
    fn dispatch_fn<T>(force: Option<Isa>, f: impl FnOnce() -> T) -> T {
        struct Op<F>(F);
        impl<T, F: FnOnce() -> T> pulp::WithSimd for Op<F> {
            type Output = T;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _simd: S) -> T {
                (self.0)()
            }
        }
        dispatch(force, Op(f))
    }

    /// Lane arithmetic is the scalar arithmetic on each lane, to the bit, through the square
    /// root, division, `max` with a NaN and a select.
    #[test]
    fn lanes_compute_what_f64_computes_lane_by_lane() {
        let a = [1.5, -2.25e-7, 3.0e9, f64::NAN];
        let b = [0.1, 7.0, -1e-300, 2.0];
        let (la, lb) = (Lanes(a), Lanes(b));
        let f = |x: f64, y: f64| (x * y + x / y - 0.3).abs().sqrt().max(y) * 1.7;
        let lanes = ((la * lb + la / lb - 0.3).abs().sqrt().max(lb)) * 1.7;
        for l in 0..4 {
            assert_eq!(lanes.0[l].to_bits(), f(a[l], b[l]).to_bits(), "lane {l}");
        }
        let picked = Lanes::select(la.gt(lb), la, lb);
        assert_eq!(picked.0[..3], [1.5, 7.0, 3.0e9]);
        assert!(Lanes::any(la.gt(lb)) && !Lanes::all(la.gt(lb)));
        assert_eq!(picked.0[3], 2.0, "NaN > 2 is false, as for f64");
    }

    /// A select hands back one operand's bits untouched (a signed zero, a NaN's payload), and
    /// the masks combine, negate and reduce as booleans do, on every vector unit.
    #[test]
    fn masks_select_bits_and_combine_as_booleans() {
        let nan = f64::from_bits(0x7ff8_0000_dead_beef);
        let a = Lanes([-0.0, nan, 1.0, 2.0]);
        let b = Lanes([0.0, 5.0, nan, -3.0]);
        let set = [true, true, false, false];
        for isa in [None, Some(Isa::Avx2), Some(Isa::Baseline)] {
            let (picked, masks) = dispatch_fn(isa, || {
                let m = LaneMask::from_bools(set);
                let both = a.ge(Lanes::splat(1.0)) & b.lt(Lanes::splat(0.0));
                let either = a.ge(Lanes::splat(1.0)) | b.eq(Lanes::splat(5.0));
                (Lanes::select(m, a, b), [both, either, !m])
            });
            let want = [(-0.0f64).to_bits(), nan.to_bits(), nan.to_bits(), (-3.0f64).to_bits()];
            assert_eq!(picked.0.map(f64::to_bits), want, "{isa:?}");
            let [both, either, not] = masks.map(|m| [0, 1, 2, 3].map(|l| m.lane(l)));
            assert_eq!(both, [false, false, false, true], "{isa:?}");
            assert_eq!(either, [false, true, true, true], "{isa:?}");
            assert_eq!(not, [false, false, true, true], "{isa:?}");
            assert!(Lanes::any(LaneMask::from_bools([false, false, false, true])));
            assert!(!Lanes::any(LaneMask::from_bools([false; 4])));
            assert!(Lanes::all(LaneMask::from_bools([true; 4])));
            assert!(!Lanes::all(LaneMask::from_bools([true, true, false, true])));
        }
    }

    #[test]
    fn dispatch_runs_the_closure_on_every_unit() {
        for isa in [None, Some(Isa::Avx512), Some(Isa::Avx2), Some(Isa::Baseline)] {
            let v = dispatch_fn(isa, || (Lanes([4.0; 8]).sqrt() * 3.0).0);
            assert_eq!(v, [6.0; 8]);
        }
        assert!(detected_isa().natural_lanes() >= 2);
    }
}
