//! Borrowed views of a step, encoded straight from the simulator's arrays.
//!
//! [`StepView::encode`] writes the same protobuf bytes as `proto::Step::encode` would for the
//! equivalent owned message, without first copying every column into a `Vec`.

use prost::encoding::{self, WireType};

use crate::error::{FormatError, Result};
use crate::proto;

/// Per-grain columns of one step (see `proto::Grains`), index = grain id.
#[derive(Debug, Clone, Copy, Default)]
pub struct GrainsView<'a> {
    /// Positions along x (flow), in σ, wrapped into `[0, box_x)`.
    pub x: &'a [f64],
    /// Positions along y (gradient), in σ, wrapped into `[0, box_y)`.
    pub y: &'a [f64],
    /// Laboratory velocities along x.
    pub vx: &'a [f64],
    /// Laboratory velocities along y.
    pub vy: &'a [f64],
}

/// Per-contact columns of one step (see `proto::Contacts`).
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactsView<'a> {
    /// First grain of each pair.
    pub i: &'a [u32],
    /// Second grain of each pair (`i < j`).
    pub j: &'a [u32],
    /// Unit normal from i to j's image, x component.
    pub nx: &'a [f64],
    /// Unit normal from i to j's image, y component.
    pub ny: &'a [f64],
    /// Surface gap at the mid-step configuration, in σ (negative = overlap).
    pub gap: &'a [f64],
    /// Normal impulse P ≥ 0 over the step.
    pub impulse: &'a [f64],
    /// Pre-collision normal relative velocity u⁻ = (v_j' − v_i)·n̂.
    pub normal_velocity_pre: &'a [f64],
    /// x image of j relative to i.
    pub image_x: &'a [i32],
    /// y image of j relative to i (across the sheared boundary).
    pub image_y: &'a [i32],
}

/// A borrowed step: what a simulator hands to a recorder.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepView<'a> {
    /// Step index n.
    pub step: u64,
    /// Time t_n: n·Δt with fixed steps, accumulated with adaptive steps (see `proto::Step`).
    pub time: f64,
    /// Strain γ̇ t.
    pub strain: f64,
    /// Lees–Edwards offset δ ∈ [0, box_x).
    pub lees_edwards_offset: f64,
    /// Grain columns.
    pub grains: GrainsView<'a>,
    /// Active-contact columns.
    pub contacts: ContactsView<'a>,
    /// Solver statistics.
    pub solver: proto::SolverStats,
    /// Online observables.
    pub diagnostics: proto::Diagnostics,
    /// Δt_n of the step that produced this state; 0 in fixed-step runs (the header's dt).
    pub dt: f64,
}

impl<'a> GrainsView<'a> {
    /// Number of grains, after checking that the columns agree.
    fn checked_len(&self, step: u64) -> Result<usize> {
        let n = self.x.len();
        if [self.y.len(), self.vx.len(), self.vy.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(FormatError::InvalidStep {
                step,
                what: format!(
                    "grain columns differ in length: x {}, y {}, vx {}, vy {}",
                    self.x.len(),
                    self.y.len(),
                    self.vx.len(),
                    self.vy.len()
                ),
            });
        }
        Ok(n)
    }

    /// Borrows the columns of an owned message.
    pub fn of(g: &'a proto::Grains) -> Self {
        Self {
            x: &g.x,
            y: &g.y,
            vx: &g.vx,
            vy: &g.vy,
        }
    }
}

impl<'a> ContactsView<'a> {
    /// Number of contacts, after checking that the columns agree.
    fn checked_len(&self, step: u64) -> Result<usize> {
        let n = self.i.len();
        let lens = [
            ("j", self.j.len()),
            ("nx", self.nx.len()),
            ("ny", self.ny.len()),
            ("gap", self.gap.len()),
            ("impulse", self.impulse.len()),
            ("normal_velocity_pre", self.normal_velocity_pre.len()),
            ("image_x", self.image_x.len()),
            ("image_y", self.image_y.len()),
        ];
        if let Some((name, len)) = lens.iter().find(|(_, l)| *l != n) {
            return Err(FormatError::InvalidStep {
                step,
                what: format!("contact column {name} has {len} entries, column i has {n}"),
            });
        }
        Ok(n)
    }

    /// Borrows the columns of an owned message.
    pub fn of(c: &'a proto::Contacts) -> Self {
        Self {
            i: &c.i,
            j: &c.j,
            nx: &c.nx,
            ny: &c.ny,
            gap: &c.gap,
            impulse: &c.impulse,
            normal_velocity_pre: &c.normal_velocity_pre,
            image_x: &c.image_x,
            image_y: &c.image_y,
        }
    }

    fn encoded_len(&self) -> usize {
        encoding::uint32::encoded_len_packed(1, self.i)
            + encoding::uint32::encoded_len_packed(2, self.j)
            + encoding::double::encoded_len_packed(3, self.nx)
            + encoding::double::encoded_len_packed(4, self.ny)
            + encoding::double::encoded_len_packed(5, self.gap)
            + encoding::double::encoded_len_packed(6, self.impulse)
            + encoding::double::encoded_len_packed(7, self.normal_velocity_pre)
            + encoding::sint32::encoded_len_packed(8, self.image_x)
            + encoding::sint32::encoded_len_packed(9, self.image_y)
    }

    fn encode_raw(&self, buf: &mut Vec<u8>) {
        encoding::uint32::encode_packed(1, self.i, buf);
        encoding::uint32::encode_packed(2, self.j, buf);
        encoding::double::encode_packed(3, self.nx, buf);
        encoding::double::encode_packed(4, self.ny, buf);
        encoding::double::encode_packed(5, self.gap, buf);
        encoding::double::encode_packed(6, self.impulse, buf);
        encoding::double::encode_packed(7, self.normal_velocity_pre, buf);
        encoding::sint32::encode_packed(8, self.image_x, buf);
        encoding::sint32::encode_packed(9, self.image_y, buf);
    }
}

impl GrainsView<'_> {
    fn encoded_len(&self) -> usize {
        encoding::double::encoded_len_packed(1, self.x)
            + encoding::double::encoded_len_packed(2, self.y)
            + encoding::double::encoded_len_packed(3, self.vx)
            + encoding::double::encoded_len_packed(4, self.vy)
    }

    fn encode_raw(&self, buf: &mut Vec<u8>) {
        encoding::double::encode_packed(1, self.x, buf);
        encoding::double::encode_packed(2, self.y, buf);
        encoding::double::encode_packed(3, self.vx, buf);
        encoding::double::encode_packed(4, self.vy, buf);
    }
}

/// Writes a length-delimited sub-message header (key and length).
fn sub_message(tag: u32, len: usize, buf: &mut Vec<u8>) {
    encoding::encode_key(tag, WireType::LengthDelimited, buf);
    encoding::encode_varint(len as u64, buf);
}

impl<'a> StepView<'a> {
    /// Borrows an owned step message (missing sub-messages read as empty).
    pub fn of(s: &'a proto::Step) -> Self {
        Self {
            step: s.step,
            time: s.time,
            strain: s.strain,
            lees_edwards_offset: s.lees_edwards_offset,
            grains: s.grains.as_ref().map(GrainsView::of).unwrap_or_default(),
            contacts: s
                .contacts
                .as_ref()
                .map(ContactsView::of)
                .unwrap_or_default(),
            solver: s.solver.unwrap_or_default(),
            diagnostics: s.diagnostics.unwrap_or_default(),
            dt: s.dt,
        }
    }

    /// Number of grains and of contacts, after checking that every column agrees.
    pub fn validate(&self) -> Result<(usize, usize)> {
        Ok((
            self.grains.checked_len(self.step)?,
            self.contacts.checked_len(self.step)?,
        ))
    }

    /// Appends the protobuf encoding of this step to `buf` (byte-identical to encoding the
    /// equivalent `proto::Step`). Checks the column lengths first.
    pub fn encode(&self, buf: &mut Vec<u8>) -> Result<()> {
        self.validate()?;
        let grains_len = self.grains.encoded_len();
        let contacts_len = self.contacts.encoded_len();
        buf.reserve(grains_len + contacts_len + 128);
        if self.step != 0 {
            encoding::uint64::encode(1, &self.step, buf);
        }
        for (tag, v) in [
            (2, self.time),
            (3, self.strain),
            (4, self.lees_edwards_offset),
        ] {
            if v.to_bits() != 0 {
                encoding::double::encode(tag, &v, buf);
            }
        }
        sub_message(5, grains_len, buf);
        self.grains.encode_raw(buf);
        sub_message(6, contacts_len, buf);
        self.contacts.encode_raw(buf);
        encoding::message::encode(7, &self.solver, buf);
        encoding::message::encode(8, &self.diagnostics, buf);
        // Absent in fixed-step runs (0), so their bytes are those of schema 1.0.
        if self.dt.to_bits() != 0 {
            encoding::double::encode(9, &self.dt, buf);
        }
        Ok(())
    }

    /// Copies the view into an owned message.
    pub fn to_owned_step(&self) -> proto::Step {
        let c = &self.contacts;
        let g = &self.grains;
        proto::Step {
            step: self.step,
            time: self.time,
            strain: self.strain,
            lees_edwards_offset: self.lees_edwards_offset,
            grains: Some(proto::Grains {
                x: g.x.to_vec(),
                y: g.y.to_vec(),
                vx: g.vx.to_vec(),
                vy: g.vy.to_vec(),
            }),
            contacts: Some(proto::Contacts {
                i: c.i.to_vec(),
                j: c.j.to_vec(),
                nx: c.nx.to_vec(),
                ny: c.ny.to_vec(),
                gap: c.gap.to_vec(),
                impulse: c.impulse.to_vec(),
                normal_velocity_pre: c.normal_velocity_pre.to_vec(),
                image_x: c.image_x.to_vec(),
                image_y: c.image_y.to_vec(),
            }),
            solver: Some(self.solver),
            diagnostics: Some(self.diagnostics),
            dt: self.dt,
        }
    }
}

/// Bitwise equality of two steps: every float compared with `to_bits` (so NaN = NaN with the
/// same payload, and 0 ≠ −0), every integer exactly. Missing sub-messages equal empty ones.
pub fn bitwise_eq(a: &proto::Step, b: &proto::Step) -> bool {
    fn f(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }
    let (x, y) = (StepView::of(a), StepView::of(b));
    let (g, h) = (x.grains, y.grains);
    let (c, d) = (x.contacts, y.contacts);
    let (s, t) = (x.solver, y.solver);
    let (p, q) = (x.diagnostics, y.diagnostics);
    let scalars = |v: &StepView<'_>, s: &proto::SolverStats, p: &proto::Diagnostics| {
        [
            v.time,
            v.dt,
            v.strain,
            v.lees_edwards_offset,
            s.residual,
            s.max_overlap,
            s.mean_overlap,
            p.static_xx,
            p.static_xy,
            p.static_yy,
            p.collisional_xx,
            p.collisional_xy,
            p.collisional_yy,
            p.kinetic_energy,
        ]
    };
    x.step == y.step
        && f(&scalars(&x, &s, &p), &scalars(&y, &t, &q))
        && (s.sweeps, s.converged, s.candidates) == (t.sweeps, t.converged, t.candidates)
        && [(g.x, h.x), (g.y, h.y), (g.vx, h.vx), (g.vy, h.vy)]
            .iter()
            .all(|(u, v)| f(u, v))
        && (c.i, c.j, c.image_x, c.image_y) == (d.i, d.j, d.image_x, d.image_y)
        && [
            (c.nx, d.nx),
            (c.ny, d.ny),
            (c.gap, d.gap),
            (c.impulse, d.impulse),
        ]
        .iter()
        .all(|(u, v)| f(u, v))
        && f(c.normal_velocity_pre, d.normal_velocity_pre)
}
