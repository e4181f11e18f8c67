//! Compact recordings (schema major 2): what a step leaves out, and how it comes back.
//!
//! A compact step stores the velocities, impulses, pair indices and images, and leaves out what
//! follows exactly from the step before it through [`crate::kinematics`]: the positions
//! (except those of grains the derivation does not reproduce, e.g. grains that crossed the
//! sheared boundary) and the contacts' normal, gap and pre-collision normal velocity. The
//! first step of every MCAP chunk is a key frame that stores every column, so a chunk never
//! depends on another one: a truncated file reads to its last complete chunk and chunks decode
//! in parallel.
//!
//! The writer ([`Compactor`]) derives each column exactly as the reader will ([`Expander`])
//! and compares the result with the simulator's values bit for bit: a column it cannot
//! reproduce is stored, so a compact recording decodes to the very steps the simulator handed
//! over whatever the derivation's corner cases (`crates/grainflow-sim/tests/compact.rs`).

use crate::kinematics::{PreviousState, StepKinematics};
use crate::lees_edwards::LeesEdwardsBox;
use crate::proto;
use crate::view::{Derived, StepView};

/// How a recording stores its steps; the header's `schema_major` says which.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Every column of every step (schema 1).
    Full,
    /// Derived columns left out between key frames (schema 2).
    Compact,
}

impl Default for Encoding {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Encoding {
    /// The encoding of new recordings unless a scene asks otherwise (`docs/format.md`,
    /// "Compact recordings", for the measurement behind it).
    pub const DEFAULT: Encoding = Encoding::Compact;

    /// Every encoding, for option parsers.
    pub const ALL: [Encoding; 2] = [Encoding::Compact, Encoding::Full];

    /// The header's `schema_major` of this encoding.
    pub fn schema_major(self) -> u32 {
        match self {
            Encoding::Full => crate::SCHEMA_MAJOR,
            Encoding::Compact => crate::SCHEMA_MAJOR_COMPACT,
        }
    }

    /// The encoding of a header's `schema_major`, if this build reads it.
    pub fn of_schema_major(major: u32) -> Option<Self> {
        match major {
            crate::SCHEMA_MAJOR => Some(Encoding::Full),
            crate::SCHEMA_MAJOR_COMPACT => Some(Encoding::Compact),
            _ => None,
        }
    }

    /// The name used in scene files and reports: `full` or `compact`.
    pub const fn name(self) -> &'static str {
        match self {
            Encoding::Full => "full",
            Encoding::Compact => "compact",
        }
    }
}

/// The run's constants the derivation needs, owned.
#[derive(Clone, Debug)]
struct Constants {
    bx: LeesEdwardsBox,
    diameter: Vec<f64>,
    fixed_dt: Option<f64>,
}

impl Constants {
    fn of(scene: &proto::ResolvedScene) -> Self {
        Constants {
            bx: LeesEdwardsBox {
                lx: scene.box_x,
                ly: scene.box_y,
                shear_rate: scene.shear_rate,
            },
            diameter: scene.diameter.clone(),
            fixed_dt: scene.stepping.is_none().then_some(scene.dt),
        }
    }

    fn kinematics(&self) -> StepKinematics<'_> {
        StepKinematics {
            bx: self.bx,
            diameter: &self.diameter,
            fixed_dt: self.fixed_dt,
        }
    }
}

/// What a compact recording left out and stored, counted by the writer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CompactStats {
    /// Steps written with every column (the first of each chunk).
    pub key_frames: u64,
    /// Steps written with derived positions.
    pub derived_steps: u64,
    /// Positions stored in derived steps because the derivation did not reproduce them.
    pub stored_positions: u64,
    /// Derived steps whose contact geometry had to be stored (a value not reproduced).
    pub stored_geometry_steps: u64,
}

/// The writer's side: decides what each step leaves out.
#[derive(Debug)]
pub(crate) struct Compactor {
    constants: Constants,
    /// The last step written, if the next one may derive from it (not after a chunk boundary).
    prev: PreviousState,
    has_prev: bool,
    x: Vec<f64>,
    y: Vec<f64>,
    stored: proto::DerivedPositions,
    stats: CompactStats,
}

impl Compactor {
    pub(crate) fn new(scene: &proto::ResolvedScene) -> Self {
        Compactor {
            constants: Constants::of(scene),
            prev: PreviousState::default(),
            has_prev: false,
            x: Vec::new(),
            y: Vec::new(),
            stored: proto::DerivedPositions::default(),
            stats: CompactStats::default(),
        }
    }

    /// The next step starts a chunk: it is a key frame.
    pub(crate) fn chunk_boundary(&mut self) {
        self.has_prev = false;
    }

    pub(crate) fn stats(&self) -> CompactStats {
        self.stats
    }

    /// Encodes `s` compactly into `buf` and remembers it for the next step.
    pub(crate) fn encode(&mut self, s: &StepView<'_>, buf: &mut Vec<u8>) -> crate::Result<()> {
        let (n, _) = s.validate()?;
        let derive = self.has_prev && s.step == self.prev.step + 1 && n == self.prev.x.len();
        if derive {
            let geometry = self.derive(s);
            s.encode_with(
                Derived {
                    positions: Some(&self.stored),
                    geometry,
                },
                buf,
            )?;
            self.stats.derived_steps += 1;
            self.stats.stored_positions += self.stored.index.len() as u64;
            self.stats.stored_geometry_steps += u64::from(!geometry && !s.contacts.i.is_empty());
        } else {
            s.encode(buf)?;
            self.stats.key_frames += 1;
        }
        let g = &s.grains;
        self.prev.set(s.step, s.time, g.x, g.y, g.vx, g.vy);
        self.has_prev = true;
        Ok(())
    }

    /// Derives `s`'s positions (filling `stored` with those not reproduced) and its contact
    /// geometry; returns whether the geometry is reproduced bit for bit.
    fn derive(&mut self, s: &StepView<'_>) -> bool {
        let kin = self.constants.kinematics();
        let prev = &self.prev;
        let (half, delta_mid) = kin.half_and_mid_offset(prev, s.dt);
        let g = &s.grains;
        kin.positions(
            prev,
            half,
            s.lees_edwards_offset,
            (g.vx, g.vy),
            (&mut self.x, &mut self.y),
        );
        let st = &mut self.stored;
        st.index.clear();
        st.x.clear();
        st.y.clear();
        for k in 0..self.x.len() {
            if self.x[k].to_bits() != g.x[k].to_bits() || self.y[k].to_bits() != g.y[k].to_bits() {
                st.index.push(k as u32);
                st.x.push(g.x[k]);
                st.y.push(g.y[k]);
            }
        }
        let c = &s.contacts;
        let n = prev.x.len();
        (0..c.i.len()).all(|k| {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            if i >= n || j >= n {
                return false;
            }
            let (geo, u) = kin.contact(prev, half, delta_mid, (i, j), (c.image_x[k], c.image_y[k]));
            geo.nx.to_bits() == c.nx[k].to_bits()
                && geo.ny.to_bits() == c.ny[k].to_bits()
                && geo.gap.to_bits() == c.gap[k].to_bits()
                && u.to_bits() == c.normal_velocity_pre[k].to_bits()
        })
    }
}

/// The reader's side: turns the compact steps of one chunk back into full ones, in order.
#[derive(Debug)]
pub(crate) struct Expander {
    constants: Constants,
    prev: PreviousState,
    has_prev: bool,
}

impl Expander {
    pub(crate) fn new(scene: &proto::ResolvedScene) -> Self {
        Expander {
            constants: Constants::of(scene),
            prev: PreviousState::default(),
            has_prev: false,
        }
    }

    /// Restores the derived columns of `s` (the next step of the chunk) in place; the error
    /// says why the step cannot be derived. Contacts the reader did not decode
    /// ([`crate::StepParts`], `None`) stay `None`: their geometry is not derived.
    pub(crate) fn expand(&mut self, s: &mut proto::Step) -> Result<(), String> {
        let grains = s.grains.get_or_insert_default();
        let contacts = s.contacts.as_mut().filter(|c| c.derived_geometry);
        let derives = grains.derived_positions.is_some() || contacts.is_some();
        if derives {
            if !self.has_prev || s.step != self.prev.step + 1 {
                return Err(format!(
                    "step {} derives from step {}, which does not precede it in its chunk",
                    s.step,
                    s.step.wrapping_sub(1)
                ));
            }
            let n = self.prev.x.len();
            if grains.vx.len() != n || grains.vy.len() != n {
                return Err(format!(
                    "step {} has {} and {} velocities, its previous step {n} grains",
                    s.step,
                    grains.vx.len(),
                    grains.vy.len()
                ));
            }
            let kin = self.constants.kinematics();
            let (half, delta_mid) = kin.half_and_mid_offset(&self.prev, s.dt);
            if let Some(c) = contacts {
                let m = c.i.len();
                if [c.j.len(), c.image_x.len(), c.image_y.len(), c.impulse.len()]
                    .iter()
                    .any(|&l| l != m)
                    || !(c.nx.is_empty()
                        && c.ny.is_empty()
                        && c.gap.is_empty()
                        && c.normal_velocity_pre.is_empty())
                {
                    return Err(format!(
                        "step {}: a contact column has the wrong length for derived geometry",
                        s.step
                    ));
                }
                for col in [&mut c.nx, &mut c.ny, &mut c.gap, &mut c.normal_velocity_pre] {
                    col.reserve(m);
                }
                for k in 0..m {
                    let (i, j) = (c.i[k] as usize, c.j[k] as usize);
                    if i >= n || j >= n {
                        return Err(format!(
                            "step {}: contact ({i}, {j}) names a grain beyond {n}",
                            s.step
                        ));
                    }
                    let (geo, u) = kin.contact(
                        &self.prev,
                        half,
                        delta_mid,
                        (i, j),
                        (c.image_x[k], c.image_y[k]),
                    );
                    c.nx.push(geo.nx);
                    c.ny.push(geo.ny);
                    c.gap.push(geo.gap);
                    c.normal_velocity_pre.push(u);
                }
                c.derived_geometry = false;
            }
            if let Some(stored) = grains.derived_positions.take() {
                if !(grains.x.is_empty() && grains.y.is_empty()) {
                    return Err(format!(
                        "step {} stores positions and says they are derived",
                        s.step
                    ));
                }
                let proto::DerivedPositions { index, x, y } = stored;
                if x.len() != index.len() || y.len() != index.len() {
                    return Err(format!(
                        "step {}: {} stored positions for {} grains",
                        s.step,
                        x.len().min(y.len()),
                        index.len()
                    ));
                }
                kin.positions(
                    &self.prev,
                    half,
                    s.lees_edwards_offset,
                    (&grains.vx, &grains.vy),
                    (&mut grains.x, &mut grains.y),
                );
                for ((&k, &xk), &yk) in index.iter().zip(&x).zip(&y) {
                    let k = k as usize;
                    if k >= n {
                        return Err(format!(
                            "step {}: stored position of grain {k} beyond {n}",
                            s.step
                        ));
                    }
                    grains.x[k] = xk;
                    grains.y[k] = yk;
                }
            }
        }
        let g = &*grains;
        if g.x.len() != g.vx.len() || g.y.len() != g.vx.len() {
            return Err(format!(
                "step {}: {} positions for {} velocities",
                s.step,
                g.x.len(),
                g.vx.len()
            ));
        }
        self.prev.set(s.step, s.time, &g.x, &g.y, &g.vx, &g.vy);
        self.has_prev = true;
        Ok(())
    }
}
