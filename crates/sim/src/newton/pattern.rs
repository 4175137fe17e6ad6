//! The cache of symbolic factorisations, one per sparsity pattern.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::linsolve::ReducedPattern;

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct PatternKey {
    dofs: usize,
    bandwidth: usize,
    fixed: Vec<usize>,
}

/// Symbolic factorisations by DOF count, bandwidth and fixed DOFs, shared by every iteration,
/// strand and settle of one backend (the analysis is the expensive, reusable half of a sparse
/// factorisation).
#[derive(Default)]
pub(super) struct PatternCache {
    patterns: Mutex<HashMap<PatternKey, Arc<ReducedPattern>>>,
    analyses: AtomicU64,
}

impl PatternCache {
    /// How many symbolic analyses have been computed.
    pub(super) fn analyses(&self) -> u64 {
        self.analyses.load(Ordering::Relaxed)
    }

    /// The cached pattern for a DOF count, bandwidth and sorted fixed DOF list.
    pub(super) fn get(
        &self,
        dofs: usize,
        bandwidth: usize,
        fixed: Vec<usize>,
    ) -> Option<Arc<ReducedPattern>> {
        let key = PatternKey {
            dofs,
            bandwidth,
            fixed,
        };
        if let Some(p) = self.patterns.lock().ok()?.get(&key) {
            return Some(Arc::clone(p));
        }
        // Analyse outside the lock; if two threads race on a new pattern, the first insert wins
        // and both count (an analysis did happen twice).
        let p = Arc::new(ReducedPattern::new(dofs, bandwidth, &key.fixed)?);
        self.analyses.fetch_add(1, Ordering::Relaxed);
        let mut map = self.patterns.lock().ok()?;
        Some(Arc::clone(map.entry(key).or_insert(p)))
    }
}
