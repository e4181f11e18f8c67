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
    pub normal_velocity_pre: Vec<f64>,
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
    /// Empties every column. Destructured field by field, so that a new column cannot be left
    /// holding the previous step's values.
    pub fn clear(&mut self) {
        let ContactSet {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            mu,
            target,
            svx,
        } = self;
        i.clear();
        j.clear();
        nx.clear();
        ny.clear();
        gap.clear();
        impulse.clear();
        normal_velocity_pre.clear();
        image_x.clear();
        image_y.clear();
        mu.clear();
        target.clear();
        svx.clear();
    }

    pub fn len(&self) -> usize {
        self.i.len()
    }
}
