//! Upper bounds on what a weave file or a WIF draft may ask for. Each is checked before
//! anything is allocated for it, so that a few bytes of input cannot exhaust memory or time;
//! an input over a bound is refused with the field, its value and the bound. Real cloth stays
//! far below them: the largest drafts weavers share have 641 × 641 threads on at most a few
//! dozen shafts (a jacquard's liftplan, one "shaft" per end, a few thousand).

/// Largest file read as a weave file or a WIF draft, bytes (the 641 × 641 drafts are 60 kB).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Most threads in one set (warp or weft): `count` of a weave file's set, `Threads` of a WIF.
pub const MAX_THREADS_PER_SET: usize = 10_000;

/// Most crossings (ends × picks) of one fabric: a pattern's `warp.count × weft.count`, a WIF's
/// warp `Threads` × weft `Threads`. Each set's bound alone admits 10⁸ crossings, whose yarn
/// paths need tens of GB; 1024 × 1024 is 2.5× the largest real drafts (641 × 641) and loads
/// in about a second in ~0.5 GB.
pub const MAX_CROSSINGS: usize = 1 << 20;

/// Most shafts or treadles of a WIF's loom (and the highest shaft or treadle number).
pub const MAX_SHAFTS: usize = 4_096;

/// Largest weave repeat a pattern may ask for: a twill's `over` and `under`, a satin's `n` and
/// `step`, a basket's `n` (the pattern's tables grow with its square).
pub const MAX_REPEAT: usize = 1_000;

/// Most control points of one explicit yarn.
pub const MAX_POINTS_PER_YARN: usize = 100_000;

/// Longest thread spacing or thickness a WIF may give, and largest pitch or radius of a weave
/// file, mm (the coarsest rug yarns are ~10 mm).
pub const MAX_THREAD_LENGTH_MM: f64 = 100.0;

/// Largest radius of a pattern's yarns as a multiple of their set's pitch: at 1 a yarn already
/// reaches its neighbours' axes (dense drafts have 0.5–0.6); at 1.5 it lies inside the next
/// two on each side, and beyond that the interpenetration search grows with the overlap, not
/// the cloth (9× the pitch took 93 s).
pub const MAX_RADIUS_PER_PITCH: f64 = 1.5;

/// Largest coordinate of an explicit yarn's control point, mm (100 m of cloth).
pub const MAX_COORDINATE_MM: f64 = 1e5;
