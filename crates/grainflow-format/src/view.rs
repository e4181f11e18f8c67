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
        // Destructured, as every site that lists a step's fields: a field added to the schema
        // is a compile error here until it is carried.
        let proto::Grains {
            x,
            y,
            vx,
            vy,
            // A view is of a full step: the reader derives a compact step's positions
            // before handing it out, so this is `None` on every step a caller sees.
            derived_positions: _,
        } = g;
        Self { x, y, vx, vy }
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
        let proto::Contacts {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
            // As `GrainsView::of`: false on every step the reader hands out.
            derived_geometry: _,
        } = c;
        Self {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
        }
    }

    fn encoded_len(&self, derived_geometry: bool) -> usize {
        let ContactsView {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
        } = *self;
        let geometry = if derived_geometry {
            encoding::bool::encoded_len(10, &true)
        } else {
            encoding::double::encoded_len_packed(3, nx)
                + encoding::double::encoded_len_packed(4, ny)
                + encoding::double::encoded_len_packed(5, gap)
                + encoding::double::encoded_len_packed(7, normal_velocity_pre)
        };
        encoding::uint32::encoded_len_packed(1, i)
            + encoding::uint32::encoded_len_packed(2, j)
            + encoding::double::encoded_len_packed(6, impulse)
            + encoding::sint32::encoded_len_packed(8, image_x)
            + encoding::sint32::encoded_len_packed(9, image_y)
            + geometry
    }

    fn encode_raw(&self, derived_geometry: bool, buf: &mut Vec<u8>) {
        let ContactsView {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
        } = *self;
        // Field order as prost writes it (ascending tags), derived columns left out.
        encoding::uint32::encode_packed(1, i, buf);
        encoding::uint32::encode_packed(2, j, buf);
        if !derived_geometry {
            encoding::double::encode_packed(3, nx, buf);
            encoding::double::encode_packed(4, ny, buf);
            encoding::double::encode_packed(5, gap, buf);
        }
        encoding::double::encode_packed(6, impulse, buf);
        if !derived_geometry {
            encoding::double::encode_packed(7, normal_velocity_pre, buf);
        }
        encoding::sint32::encode_packed(8, image_x, buf);
        encoding::sint32::encode_packed(9, image_y, buf);
        if derived_geometry {
            encoding::bool::encode(10, &true, buf);
        }
    }
}

impl GrainsView<'_> {
    fn encoded_len(&self, derived: Option<&proto::DerivedPositions>) -> usize {
        let GrainsView { x, y, vx, vy } = *self;
        let positions = match derived {
            Some(d) => encoding::message::encoded_len(5, d),
            None => {
                encoding::double::encoded_len_packed(1, x)
                    + encoding::double::encoded_len_packed(2, y)
            }
        };
        positions
            + encoding::double::encoded_len_packed(3, vx)
            + encoding::double::encoded_len_packed(4, vy)
    }

    fn encode_raw(&self, derived: Option<&proto::DerivedPositions>, buf: &mut Vec<u8>) {
        let GrainsView { x, y, vx, vy } = *self;
        if derived.is_none() {
            encoding::double::encode_packed(1, x, buf);
            encoding::double::encode_packed(2, y, buf);
        }
        encoding::double::encode_packed(3, vx, buf);
        encoding::double::encode_packed(4, vy, buf);
        if let Some(d) = derived {
            encoding::message::encode(5, d, buf);
        }
    }
}

/// What a compact step leaves out for the reader to derive ([`StepView::encode_with`]).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Derived<'a> {
    /// The positions are derived; these are the grains whose positions are stored instead.
    pub positions: Option<&'a proto::DerivedPositions>,
    /// The contact geometry (nx, ny, gap, normal_velocity_pre) is derived.
    pub geometry: bool,
}

/// Writes a length-delimited sub-message header (key and length).
fn sub_message(tag: u32, len: usize, buf: &mut Vec<u8>) {
    encoding::encode_key(tag, WireType::LengthDelimited, buf);
    encoding::encode_varint(len as u64, buf);
}

impl<'a> StepView<'a> {
    /// Borrows an owned step message (missing sub-messages read as empty).
    pub fn of(s: &'a proto::Step) -> Self {
        let proto::Step {
            step,
            time,
            strain,
            lees_edwards_offset,
            grains,
            contacts,
            solver,
            diagnostics,
            dt,
        } = s;
        Self {
            step: *step,
            time: *time,
            strain: *strain,
            lees_edwards_offset: *lees_edwards_offset,
            grains: grains.as_ref().map(GrainsView::of).unwrap_or_default(),
            contacts: contacts.as_ref().map(ContactsView::of).unwrap_or_default(),
            solver: solver.unwrap_or_default(),
            diagnostics: diagnostics.unwrap_or_default(),
            dt: *dt,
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
        self.encode_with(Derived::default(), buf)
    }

    /// [`encode`](Self::encode) leaving out what `derived` says the reader derives (a compact
    /// step, schema 2): the positions, replaced by their stored exceptions, and the contact
    /// geometry. The omitted columns must still be in the view (their lengths are checked).
    pub(crate) fn encode_with(&self, derived: Derived<'_>, buf: &mut Vec<u8>) -> Result<()> {
        self.validate()?;
        let StepView {
            step,
            time,
            strain,
            lees_edwards_offset,
            grains,
            contacts,
            solver,
            diagnostics,
            dt,
        } = *self;
        let Derived {
            positions,
            geometry,
        } = derived;
        let grains_len = grains.encoded_len(positions);
        let contacts_len = contacts.encoded_len(geometry);
        buf.reserve(grains_len + contacts_len + 128);
        if step != 0 {
            encoding::uint64::encode(1, &step, buf);
        }
        for (tag, v) in [(2, time), (3, strain), (4, lees_edwards_offset)] {
            if v.to_bits() != 0 {
                encoding::double::encode(tag, &v, buf);
            }
        }
        sub_message(5, grains_len, buf);
        grains.encode_raw(positions, buf);
        sub_message(6, contacts_len, buf);
        contacts.encode_raw(geometry, buf);
        encoding::message::encode(7, &solver, buf);
        encoding::message::encode(8, &diagnostics, buf);
        // Absent in fixed-step runs (0), so their bytes are those of schema 1.0.
        if dt.to_bits() != 0 {
            encoding::double::encode(9, &dt, buf);
        }
        Ok(())
    }

    /// Copies the view into an owned message, reusing `dst`'s allocations (a sink handing
    /// steps to another thread recycles its buffers this way).
    pub fn copy_into(&self, dst: &mut proto::Step) {
        let StepView {
            step,
            time,
            strain,
            lees_edwards_offset,
            grains,
            contacts,
            solver,
            diagnostics,
            dt,
        } = *self;
        fn put<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
            dst.clear();
            dst.extend_from_slice(src);
        }
        let g = dst.grains.get_or_insert_default();
        let GrainsView { x, y, vx, vy } = grains;
        put(&mut g.x, x);
        put(&mut g.y, y);
        put(&mut g.vx, vx);
        put(&mut g.vy, vy);
        g.derived_positions = None;
        let c = dst.contacts.get_or_insert_default();
        let ContactsView {
            i,
            j,
            nx,
            ny,
            gap,
            impulse,
            normal_velocity_pre,
            image_x,
            image_y,
        } = contacts;
        put(&mut c.i, i);
        put(&mut c.j, j);
        put(&mut c.nx, nx);
        put(&mut c.ny, ny);
        put(&mut c.gap, gap);
        put(&mut c.impulse, impulse);
        put(&mut c.normal_velocity_pre, normal_velocity_pre);
        put(&mut c.image_x, image_x);
        put(&mut c.image_y, image_y);
        c.derived_geometry = false;
        dst.step = step;
        dst.time = time;
        dst.strain = strain;
        dst.lees_edwards_offset = lees_edwards_offset;
        dst.solver = Some(solver);
        dst.diagnostics = Some(diagnostics);
        dst.dt = dt;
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
                derived_positions: None,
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
                derived_geometry: false,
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
    // The compact-step markers, which views do not carry (a step the reader hands out has
    // neither).
    let derived = |s: &proto::Step| {
        let positions = s
            .grains
            .as_ref()
            .and_then(|g| g.derived_positions.as_ref())
            .map(|proto::DerivedPositions { index, x, y }| {
                let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                (index.clone(), bits(x), bits(y))
            });
        let geometry = s.contacts.as_ref().is_some_and(|c| c.derived_geometry);
        (positions, geometry)
    };
    let (p, q) = (fields(&StepView::of(a)), fields(&StepView::of(b)));
    derived(a) == derived(b)
        && p.scalars == q.scalars
        && p.floats.len() == q.floats.len()
        && p.floats.iter().zip(&q.floats).all(|(u, v)| f(u, v))
        && p.unsigned == q.unsigned
        && p.signed == q.signed
}

/// Every field of a step, for [`bitwise_eq`]: the scalars as bits, the columns as slices.
struct Fields<'a> {
    scalars: Vec<u64>,
    floats: Vec<&'a [f64]>,
    unsigned: Vec<&'a [u32]>,
    signed: Vec<&'a [i32]>,
}

/// Each struct destructured field by field (no `..`), so a field added to the schema is a
/// compile error here until it is compared: the determinism and resume tests, which compare
/// with [`bitwise_eq`], then cannot silently ignore it.
fn fields<'a>(v: &StepView<'a>) -> Fields<'a> {
    let StepView {
        step,
        time,
        strain,
        lees_edwards_offset,
        grains,
        contacts,
        solver,
        diagnostics,
        dt,
    } = *v;
    let GrainsView { x, y, vx, vy } = grains;
    let ContactsView {
        i,
        j,
        nx,
        ny,
        gap,
        impulse,
        normal_velocity_pre,
        image_x,
        image_y,
    } = contacts;
    let proto::SolverStats {
        sweeps,
        residual,
        converged,
        candidates,
        max_overlap,
        mean_overlap,
    } = solver;
    let proto::Diagnostics {
        static_xx,
        static_xy,
        static_yy,
        collisional_xx,
        collisional_xy,
        collisional_yy,
        kinetic_energy,
    } = diagnostics;
    Fields {
        scalars: vec![
            step,
            time.to_bits(),
            strain.to_bits(),
            lees_edwards_offset.to_bits(),
            dt.to_bits(),
            u64::from(sweeps),
            residual.to_bits(),
            u64::from(converged),
            u64::from(candidates),
            max_overlap.to_bits(),
            mean_overlap.to_bits(),
            static_xx.to_bits(),
            static_xy.to_bits(),
            static_yy.to_bits(),
            collisional_xx.to_bits(),
            collisional_xy.to_bits(),
            collisional_yy.to_bits(),
            kinetic_energy.to_bits(),
        ],
        floats: vec![x, y, vx, vy, nx, ny, gap, impulse, normal_velocity_pre],
        unsigned: vec![i, j],
        signed: vec![image_x, image_y],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn populated() -> proto::Step {
        proto::Step {
            step: 7,
            time: 0.5,
            strain: 0.25,
            lees_edwards_offset: 1.5,
            grains: Some(proto::Grains {
                x: vec![1.0, 2.0],
                y: vec![3.0, 4.0],
                vx: vec![0.1, 0.2],
                vy: vec![0.3, 0.4],
                derived_positions: None,
            }),
            contacts: Some(proto::Contacts {
                i: vec![0],
                j: vec![1],
                nx: vec![0.6],
                ny: vec![0.8],
                gap: vec![-1e-4],
                impulse: vec![2e-3],
                normal_velocity_pre: vec![-0.7],
                image_x: vec![1],
                image_y: vec![-1],
                derived_geometry: false,
            }),
            solver: Some(proto::SolverStats {
                sweeps: 12,
                residual: 1e-7,
                converged: true,
                candidates: 3,
                max_overlap: 1e-4,
                mean_overlap: 5e-5,
            }),
            diagnostics: Some(proto::Diagnostics {
                static_xx: 1.0,
                static_xy: 2.0,
                static_yy: 3.0,
                collisional_xx: 4.0,
                collisional_xy: 5.0,
                collisional_yy: 6.0,
                kinetic_energy: 7.0,
            }),
            dt: 1e-3,
        }
    }

    /// A change in any one field, including 0 → −0, makes two steps unequal.
    #[test]
    fn bitwise_eq_sees_every_field() {
        let a = populated();
        assert!(bitwise_eq(&a, &a.clone()));
        type Mutation = fn(&mut proto::Step);
        let mutations: Vec<(&str, Mutation)> = vec![
            ("step", |s| s.step += 1),
            ("time", |s| s.time = -s.time),
            ("strain", |s| s.strain += 1.0),
            ("lees_edwards_offset", |s| s.lees_edwards_offset += 1.0),
            ("dt", |s| s.dt = 0.0),
            ("x", |s| s.grains.as_mut().unwrap().x[1] += 1.0),
            ("y", |s| s.grains.as_mut().unwrap().y[0] += 1.0),
            ("vx", |s| {
                s.grains.as_mut().unwrap().vx.pop();
            }),
            ("vy", |s| s.grains.as_mut().unwrap().vy[0] = -0.3),
            ("i", |s| s.contacts.as_mut().unwrap().i[0] = 1),
            ("j", |s| s.contacts.as_mut().unwrap().j[0] = 0),
            ("nx", |s| s.contacts.as_mut().unwrap().nx[0] = 0.0),
            ("ny", |s| s.contacts.as_mut().unwrap().ny[0] = 0.0),
            ("gap", |s| s.contacts.as_mut().unwrap().gap[0] = 0.0),
            ("impulse", |s| s.contacts.as_mut().unwrap().impulse[0] = 0.0),
            ("normal_velocity_pre", |s| {
                s.contacts.as_mut().unwrap().normal_velocity_pre[0] = 0.0;
            }),
            ("image_x", |s| s.contacts.as_mut().unwrap().image_x[0] = 0),
            ("image_y", |s| s.contacts.as_mut().unwrap().image_y[0] = 0),
            ("sweeps", |s| s.solver.as_mut().unwrap().sweeps = 0),
            ("residual", |s| s.solver.as_mut().unwrap().residual = 0.0),
            ("converged", |s| {
                s.solver.as_mut().unwrap().converged = false;
            }),
            ("candidates", |s| s.solver.as_mut().unwrap().candidates = 0),
            ("max_overlap", |s| {
                s.solver.as_mut().unwrap().max_overlap = 0.0;
            }),
            ("mean_overlap", |s| {
                s.solver.as_mut().unwrap().mean_overlap = 0.0;
            }),
            ("static_xx", |s| {
                s.diagnostics.as_mut().unwrap().static_xx = 0.0;
            }),
            ("static_xy", |s| {
                s.diagnostics.as_mut().unwrap().static_xy = 0.0;
            }),
            ("static_yy", |s| {
                s.diagnostics.as_mut().unwrap().static_yy = 0.0;
            }),
            ("collisional_xx", |s| {
                s.diagnostics.as_mut().unwrap().collisional_xx = 0.0;
            }),
            ("collisional_xy", |s| {
                s.diagnostics.as_mut().unwrap().collisional_xy = 0.0;
            }),
            ("collisional_yy", |s| {
                s.diagnostics.as_mut().unwrap().collisional_yy = 0.0;
            }),
            ("kinetic_energy", |s| {
                s.diagnostics.as_mut().unwrap().kinetic_energy = -0.0;
            }),
        ];
        for (name, m) in mutations {
            let mut b = a.clone();
            m(&mut b);
            assert!(!bitwise_eq(&a, &b), "a change of {name} went unseen");
        }
        // 0 and −0 differ.
        let (mut z, mut m) = (a.clone(), a.clone());
        z.strain = 0.0;
        m.strain = -0.0;
        assert!(!bitwise_eq(&z, &m));
    }
}
