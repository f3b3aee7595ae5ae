//! The proptest configuration of the property tests: reproducible by default.
//!
//! - The RNG seed is [`DEFAULT_SEED`] unless `PROPTEST_RNG_SEED` gives another one, so every
//!   run (CI included) draws the same cases; the first panic of a test binary prints the
//!   seed and how to rerun with it.
//! - Failures are persisted in `<test file>.proptest-regressions` next to the test file
//!   and every case listed there runs first, before the seeded ones.
//! - Discards (`prop_assume!`) are bounded: more than [`max_discards`] of a property's cases
//!   fail the test ("Too many global rejects"), and the count is in that message.

use proptest::test_runner::{Config, FileFailurePersistence, RngSeed};
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};

/// The seed of every property test when `PROPTEST_RNG_SEED` is not set.
pub const DEFAULT_SEED: u64 = 0x6b65_7374_7265_6c00;

/// The seed in effect: `PROPTEST_RNG_SEED` (a decimal `u64`) or [`DEFAULT_SEED`].
pub fn seed() -> u64 {
    std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(DEFAULT_SEED)
}

/// The most discards allowed for `cases` cases: one in eight, at least one.
pub fn max_discards(cases: u32) -> u32 {
    (cases / 8).max(1)
}

static HOOK: Once = Once::new();
static PRINTED: AtomicBool = AtomicBool::new(false);

/// Chains a panic hook that prints the seed once per process, on the first panic.
fn install_seed_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            previous(info);
            if !PRINTED.swap(true, Ordering::SeqCst) {
                let seed = seed();
                eprintln!(
                    "proptest seed: {seed} (rerun with PROPTEST_RNG_SEED={seed}; a shrunk \
                     failure is also saved in the test file's .proptest-regressions)"
                );
            }
        }));
    });
}

/// `cases` cases, the seed of [`seed`], persistence next to the test file, at most
/// [`max_discards`] discards.
pub fn config(cases: u32) -> Config {
    install_seed_hook();
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed()),
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        max_global_rejects: max_discards(cases),
        ..Config::default()
    }
}
