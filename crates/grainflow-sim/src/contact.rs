//! The contacts of one step as the engine keeps them: struct of arrays sorted by pair (i, j),
//! the order they are recorded in and the key of the warm start.

/// Contacts (candidate or active) of one step, struct of arrays, sorted by (i, j).
#[derive(Clone, Debug, Default)]
pub(crate) struct ContactSet {
    pub i: Vec<u32>,
    pub j: Vec<u32>,
    pub nx: Vec<f64>,
    pub ny: Vec<f64>,
    pub gap: Vec<f64>,
    pub impulse: Vec<f64>,
    pub u_pre: Vec<f64>,
    pub image_x: Vec<i32>,
    pub image_y: Vec<i32>,
    // Solver-only columns (empty in the active set).
    /// Reduced mass μ = m_i m_j / (m_i + m_j).
    pub mu: Vec<f64>,
    /// Newton target b = −e min(u⁻, 0) of the post-impact normal velocity.
    pub target: Vec<f64>,
    /// x velocity of j's image relative to the primary cell (k_y γ̇ L_y).
    pub svx: Vec<f64>,
}

impl ContactSet {
    pub fn clear(&mut self) {
        self.i.clear();
        self.j.clear();
        self.nx.clear();
        self.ny.clear();
        self.gap.clear();
        self.impulse.clear();
        self.u_pre.clear();
        self.image_x.clear();
        self.image_y.clear();
        self.mu.clear();
        self.target.clear();
        self.svx.clear();
    }

    pub fn len(&self) -> usize {
        self.i.len()
    }
}
