//! How many values a per-curve attribute holds, whatever the format calls it (USD's
//! `interpolation`, Alembic's `geoScope`): one for the groom, one per curve or one per vertex.

/// The scope of an attribute's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scope {
    /// One value for every vertex.
    Constant,
    /// One value per curve.
    Uniform,
    /// One value per vertex.
    Vertex,
}

impl Scope {
    /// The scope `len` values imply without metadata: a vertex count first, then a curve
    /// count, then one value.
    pub fn of_len(len: usize, curves: usize, vertices: usize) -> Option<Scope> {
        if len == vertices {
            Some(Scope::Vertex)
        } else if len == curves {
            Some(Scope::Uniform)
        } else if len == 1 {
            Some(Scope::Constant)
        } else {
            None
        }
    }

    /// The scope's name in messages: `constant`, `uniform` or `vertex`.
    pub fn name(self) -> &'static str {
        match self {
            Scope::Constant => "constant",
            Scope::Uniform => "uniform",
            Scope::Vertex => "vertex",
        }
    }

    /// How many values this scope needs.
    pub fn expected(self, curves: usize, vertices: usize) -> usize {
        match self {
            Scope::Constant => 1,
            Scope::Uniform => curves,
            Scope::Vertex => vertices,
        }
    }

    /// `values` (as many as [`Scope::expected`]) as one per vertex of curves of `counts`.
    pub fn expand<T: Clone>(self, values: Vec<T>, counts: &[usize], vertices: usize) -> Vec<T> {
        match self {
            Scope::Constant => vec![values[0].clone(); vertices],
            Scope::Uniform => counts
                .iter()
                .zip(values)
                .flat_map(|(&n, v)| std::iter::repeat_n(v, n))
                .collect(),
            Scope::Vertex => values,
        }
    }
}
