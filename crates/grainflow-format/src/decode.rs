//! Decoding of step messages: prost's protobuf decoding, with the per-grain and per-contact
//! `repeated double` columns copied in bulk.
//!
//! prost decodes a packed `repeated double` one value at a time (a bounds check and a `push`
//! per value, the vector growing by doubling); a step holds ~10⁴ such values, so that loop
//! was the largest single cost of reading a recording. Here a packed double column is one
//! length check and one copy of `8 n` little-endian bytes (the wire format of `double`), and
//! a packed varint column (pair indices, images) is one loop that reads one- and two-byte
//! varints inline. Every other field, including
//! unpacked encodings of the same columns, unknown fields and repeated occurrences of a
//! sub-message (merged, as protobuf requires), goes through prost's generated `merge_field`,
//! so the result is the message prost would decode (tested against it below).

use prost::encoding::{DecodeContext, WireType, decode_key, decode_varint};
use prost::{DecodeError, Message};

use crate::proto;
use crate::reader::StepParts;

/// Why a step message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub(crate) enum StepDecodeError {
    /// Reported by prost.
    #[error(transparent)]
    Prost(#[from] DecodeError),
    /// Found by the bulk column decoding.
    #[error("{0}")]
    Malformed(String),
}

type Result<T> = std::result::Result<T, StepDecodeError>;

/// Decodes the `parts` of a step message (the inverse of [`crate::StepView::encode`] with
/// [`StepParts::ALL`]); a part left out is skipped, its field `None`.
pub(crate) fn decode_step(mut buf: &[u8], parts: StepParts) -> Result<proto::Step> {
    let mut step = proto::Step::default();
    let ctx = DecodeContext::default();
    while !buf.is_empty() {
        let (tag, wire_type) = decode_key(&mut buf)?;
        match (tag, wire_type) {
            (5, WireType::LengthDelimited) => {
                let body = delimited(&mut buf)?;
                merge_grains(step.grains.get_or_insert_default(), body, &ctx)?;
            }
            (6, WireType::LengthDelimited) => {
                let body = delimited(&mut buf)?;
                if parts.contacts {
                    merge_contacts(step.contacts.get_or_insert_default(), body, &ctx)?;
                }
            }
            _ => step.merge_field(tag, wire_type, &mut buf, ctx.clone())?,
        }
    }
    Ok(step)
}

/// Splits off the body of a length-delimited field (its length varint already next in `buf`).
fn delimited<'a>(buf: &mut &'a [u8]) -> Result<&'a [u8]> {
    let len = decode_varint(buf)?;
    let len = usize::try_from(len)
        .ok()
        .filter(|&l| l <= buf.len())
        .ok_or_else(|| {
            StepDecodeError::Malformed(format!(
                "a field of {len} bytes overruns its message ({} bytes left)",
                buf.len()
            ))
        })?;
    let (body, rest) = buf.split_at(len);
    *buf = rest;
    Ok(body)
}

/// Appends a packed `repeated double` body to `column`.
fn extend_doubles(column: &mut Vec<f64>, body: &[u8]) -> Result<()> {
    if !body.len().is_multiple_of(8) {
        return Err(StepDecodeError::Malformed(format!(
            "packed double field of {} bytes: not a multiple of 8",
            body.len()
        )));
    }
    column.reserve(body.len() / 8);
    column.extend(
        body.chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default())),
    );
    Ok(())
}

/// Appends a packed `repeated uint32` or `sint32` body to `column`, each varint converted by
/// `of` (prost's conversions: [`uint32_of`], [`sint32_of`]). One- and two-byte varints (every
/// image and every pair index below 16 384) are read inline; longer ones, and malformed ones,
/// go through prost's `decode_varint`, which reports what prost would.
fn extend_varints<T>(column: &mut Vec<T>, mut body: &[u8], of: impl Fn(u64) -> T) -> Result<()> {
    column.reserve(body.len()); // a varint takes at least one byte
    while let Some(&b0) = body.first() {
        if b0 < 0x80 {
            column.push(of(u64::from(b0)));
            body = &body[1..];
        } else if let Some(&b1) = body.get(1).filter(|&&b1| b1 < 0x80) {
            column.push(of(u64::from(b0 & 0x7f) | (u64::from(b1) << 7)));
            body = &body[2..];
        } else {
            column.push(of(decode_varint(&mut body)?));
        }
    }
    Ok(())
}

/// prost's `uint32` from a varint: its low 32 bits.
fn uint32_of(v: u64) -> u32 {
    v as u32
}

/// prost's `sint32` from a varint: the low 32 bits, zigzag-decoded.
fn sint32_of(v: u64) -> i32 {
    let v = v as u32;
    ((v >> 1) as i32) ^ -((v & 1) as i32)
}

fn merge_grains(g: &mut proto::Grains, mut buf: &[u8], ctx: &DecodeContext) -> Result<()> {
    while !buf.is_empty() {
        let (tag, wire_type) = decode_key(&mut buf)?;
        let column = match tag {
            1 => &mut g.x,
            2 => &mut g.y,
            3 => &mut g.vx,
            4 => &mut g.vy,
            _ => {
                g.merge_field(tag, wire_type, &mut buf, ctx.clone())?;
                continue;
            }
        };
        if wire_type == WireType::LengthDelimited {
            extend_doubles(column, delimited(&mut buf)?)?;
        } else {
            g.merge_field(tag, wire_type, &mut buf, ctx.clone())?;
        }
    }
    Ok(())
}

fn merge_contacts(c: &mut proto::Contacts, mut buf: &[u8], ctx: &DecodeContext) -> Result<()> {
    while !buf.is_empty() {
        let (tag, wire_type) = decode_key(&mut buf)?;
        let packed = wire_type == WireType::LengthDelimited;
        let doubles = match tag {
            3 => Some(&mut c.nx),
            4 => Some(&mut c.ny),
            5 => Some(&mut c.gap),
            6 => Some(&mut c.impulse),
            7 => Some(&mut c.normal_velocity_pre),
            _ => None,
        };
        match (doubles, tag) {
            (Some(column), _) if packed => extend_doubles(column, delimited(&mut buf)?)?,
            (None, 1) if packed => extend_varints(&mut c.i, delimited(&mut buf)?, uint32_of)?,
            (None, 2) if packed => extend_varints(&mut c.j, delimited(&mut buf)?, uint32_of)?,
            (None, 8) if packed => {
                extend_varints(&mut c.image_x, delimited(&mut buf)?, sint32_of)?;
            }
            (None, 9) if packed => {
                extend_varints(&mut c.image_y, delimited(&mut buf)?, sint32_of)?;
            }
            _ => c.merge_field(tag, wire_type, &mut buf, ctx.clone())?,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use prost::encoding;

    use super::*;
    use crate::view::bitwise_eq;

    fn sample_step(n: usize, k: usize) -> proto::Step {
        let f = |s: f64| (0..n).map(|a| s * a as f64 - 0.3).collect::<Vec<_>>();
        let g = |s: f64| (0..k).map(|a| s * a as f64 + 1e-300).collect::<Vec<_>>();
        proto::Step {
            step: 17,
            time: 0.017,
            strain: -0.5,
            lees_edwards_offset: 3.25,
            grains: Some(proto::Grains {
                x: f(0.5),
                y: f(-1.5),
                vx: f(f64::MIN_POSITIVE),
                vy: f(1e300),
                derived_positions: None,
            }),
            contacts: Some(proto::Contacts {
                i: (0..k as u32).collect(),
                j: (0..k as u32).map(|a| a * 300 + 1).collect(),
                nx: g(0.1),
                ny: g(-0.2),
                gap: g(-1e-9),
                impulse: g(2.0),
                normal_velocity_pre: g(-3.0),
                image_x: (0..k as i32).map(|a| a % 3 - 1).collect(),
                image_y: (0..k as i32).map(|a| -(a % 2)).collect(),
                derived_geometry: false,
            }),
            solver: Some(proto::SolverStats {
                sweeps: 12,
                residual: 1e-7,
                converged: true,
                candidates: 40,
                max_overlap: 0.01,
                mean_overlap: 0.001,
            }),
            diagnostics: Some(proto::Diagnostics {
                static_xx: 1.0,
                kinetic_energy: 2.0,
                ..Default::default()
            }),
            dt: 2.5e-4,
        }
    }

    #[test]
    fn bulk_decoding_equals_prost_on_packed_steps() {
        for (n, k) in [(0, 0), (1, 0), (3, 1), (1000, 1500)] {
            let s = sample_step(n, k);
            let bytes = s.encode_to_vec();
            let ours = decode_step(&bytes, StepParts::ALL).unwrap();
            assert!(bitwise_eq(&ours, &proto::Step::decode(&bytes[..]).unwrap()));
            assert!(bitwise_eq(&ours, &s));
        }
    }

    #[test]
    fn steps_decoded_without_contacts_are_the_full_steps_less_their_contacts() {
        for (n, k) in [(0, 0), (3, 1), (1000, 1500)] {
            let s = sample_step(n, k);
            let bytes = s.encode_to_vec();
            let ours = decode_step(&bytes, StepParts::GRAINS).unwrap();
            assert!(ours.contacts.is_none());
            let expected = proto::Step {
                contacts: None,
                ..s.clone()
            };
            assert!(bitwise_eq(&ours, &expected));
        }
    }

    #[test]
    fn unpacked_columns_unknown_fields_and_split_sub_messages_decode_as_prost_does() {
        // Grains in two occurrences (merged: columns concatenate), x unpacked in the first;
        // contacts with unpacked doubles and varints; an unknown field at every level.
        let s = sample_step(4, 3);
        let (g, c) = (s.grains.clone().unwrap(), s.contacts.clone().unwrap());
        let mut grains1 = Vec::new();
        encoding::double::encode_repeated(1, &g.x[..2], &mut grains1);
        encoding::double::encode_packed(2, &g.y, &mut grains1);
        encoding::uint64::encode(99, &7, &mut grains1);
        let mut grains2 = Vec::new();
        encoding::double::encode_packed(1, &g.x[2..], &mut grains2);
        let mut contacts = Vec::new();
        encoding::uint32::encode_repeated(1, &c.i, &mut contacts);
        encoding::uint32::encode_packed(2, &c.j, &mut contacts);
        encoding::double::encode_repeated(3, &c.nx, &mut contacts);
        encoding::double::encode_packed(6, &c.impulse, &mut contacts);
        encoding::sint32::encode_packed(8, &c.image_x, &mut contacts);
        encoding::string::encode(50, &"later field".to_owned(), &mut contacts);
        let mut bytes = Vec::new();
        encoding::uint64::encode(1, &s.step, &mut bytes);
        for body in [&grains1, &grains2] {
            encoding::bytes::encode(5, body, &mut bytes);
        }
        encoding::bytes::encode(6, &contacts, &mut bytes);
        encoding::fixed32::encode(77, &5, &mut bytes);
        encoding::message::encode(7, &s.solver.unwrap(), &mut bytes);
        let ours = decode_step(&bytes, StepParts::ALL).unwrap();
        let theirs = proto::Step::decode(&bytes[..]).unwrap();
        assert!(bitwise_eq(&ours, &theirs));
        assert_eq!(ours.grains.as_ref().unwrap().x, g.x);
        assert_eq!(ours.contacts.as_ref().unwrap().nx, c.nx);
    }

    /// Packed varint bodies of every kind the bulk loop distinguishes (one, two and more bytes,
    /// values beyond 32 bits, non-canonical and unterminated varints, over-long ones), as the
    /// pair indices (uint32) and images (sint32): decoded as prost decodes them, or refused
    /// where prost refuses them.
    #[test]
    fn packed_varint_columns_decode_as_prost_does() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut ok, mut refused) = (0, 0);
        for case in 0..4000 {
            let mut body = Vec::new();
            for _ in 0..(next() % 12) {
                match next() % 6 {
                    0 => body.push((next() % 128) as u8),
                    1 => body.extend([0x80 | (next() % 128) as u8, (next() % 128) as u8]),
                    2 => encoding::encode_varint(next() >> (next() % 64), &mut body),
                    3 => body.extend([0x80, 0x80, 0x00]),
                    4 => body.push(0x80 | (next() % 128) as u8),
                    _ => body.extend([0xff; 11]),
                }
            }
            let tag = [1, 2, 8, 9][case % 4];
            let mut contacts = Vec::new();
            encoding::bytes::encode(tag, &body, &mut contacts);
            let mut bytes = Vec::new();
            encoding::bytes::encode(6, &contacts, &mut bytes);
            let ours = decode_step(&bytes, StepParts::ALL);
            let theirs = proto::Step::decode(&bytes[..]);
            match (&ours, &theirs) {
                (Ok(a), Ok(b)) => {
                    assert!(bitwise_eq(a, b), "case {case}: {body:02x?}");
                    ok += 1;
                }
                (Err(_), Err(_)) => refused += 1,
                _ => panic!("case {case}, tag {tag}: ours {ours:?}, prost {theirs:?}"),
            }
        }
        assert!(ok > 500 && refused > 500, "{ok} decoded, {refused} refused");
    }

    #[test]
    fn malformed_columns_are_errors_not_panics() {
        let bytes = sample_step(10, 10).encode_to_vec();
        // Every truncation: an error wherever prost reports one, never a panic.
        for cut in 0..bytes.len() {
            let ours = decode_step(&bytes[..cut], StepParts::ALL);
            let theirs = proto::Step::decode(&bytes[..cut]);
            assert_eq!(ours.is_ok(), theirs.is_ok(), "cut at {cut}");
        }
        // A packed double column whose length is not a multiple of 8.
        let mut grains = Vec::new();
        encoding::bytes::encode(1, &vec![0u8; 12], &mut grains);
        let mut bytes = Vec::new();
        encoding::bytes::encode(5, &grains, &mut bytes);
        let e = decode_step(&bytes, StepParts::ALL).unwrap_err();
        assert!(e.to_string().contains("multiple of 8"), "{e}");
        assert!(proto::Step::decode(&bytes[..]).is_err());
    }
}
