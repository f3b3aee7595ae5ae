//! clarabel as a kept solver: `kestrel_oracle`'s [`ClarabelQp`], built once for the
//! constant `H` and `A` and updated with `update_q` / `update_b` for each instance
//! (clarabel 0.11's `DefaultSolver` API), its fastest honest mode on a sequence of QPs that
//! share their matrices. The benchmark times it with [`timing_settings`] and takes its
//! accuracy reference with [`reference_settings`].

pub use kestrel_oracle::{ClarabelQp, reference_settings, timing_settings};

/// One clarabel answer (`kestrel_oracle::Answer` for the corpus's `N = M = 60`).
pub type ClarabelAnswer<const N: usize, const M: usize> = kestrel_oracle::Answer<N, M>;
