//! Accessor reading with full validation: every offset, stride, count and index is checked
//! against the real buffer bytes before a single value is read. Sparse accessors supported.
//!
//! Normalized integers decode per glTF: `max(c / 127, -1)` for BYTE, `c / 255` for
//! UNSIGNED_BYTE, `max(c / 32767, -1)` for SHORT, `c / 65535` for UNSIGNED_SHORT.

use crate::error::GltfError;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;
use gltf::json::Root;

/// The type an accessor must have for a given use.
pub struct Expect<'a> {
    /// What the accessor is used for, for messages ("POSITION", "animation 0 sampler 2 input").
    pub usage: &'a str,
    /// Allowed element types.
    pub types: &'a [Type],
    /// Allowed (component type, normalized) pairs.
    pub components: &'a [(ComponentType, bool)],
}

pub const FLOAT: &[(ComponentType, bool)] = &[(ComponentType::F32, false)];
/// Floats or normalized integers (weights, quantized rotations, morph deltas, colors).
pub const FLOAT_OR_NORMALIZED: &[(ComponentType, bool)] = &[
    (ComponentType::F32, false),
    (ComponentType::I8, true),
    (ComponentType::U8, true),
    (ComponentType::I16, true),
    (ComponentType::U16, true),
];
/// Anything KHR_mesh_quantization allows for positions and morph deltas.
pub const QUANTIZED: &[(ComponentType, bool)] = &[
    (ComponentType::F32, false),
    (ComponentType::I8, true),
    (ComponentType::U8, true),
    (ComponentType::I16, true),
    (ComponentType::U16, true),
    (ComponentType::I8, false),
    (ComponentType::U8, false),
    (ComponentType::I16, false),
    (ComponentType::U16, false),
];
pub const UNSIGNED_INT: &[(ComponentType, bool)] = &[
    (ComponentType::U8, false),
    (ComponentType::U16, false),
    (ComponentType::U32, false),
];

/// Largest element count an accessor may claim (2^28: far above any real asset, small
/// enough that count × element size never overflows).
const MAX_COUNT: u64 = 1 << 28;

pub fn component_size(c: ComponentType) -> usize {
    match c {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    }
}

pub fn type_dims(t: Type) -> usize {
    match t {
        Type::Scalar => 1,
        Type::Vec2 => 2,
        Type::Vec3 => 3,
        Type::Vec4 | Type::Mat2 => 4,
        Type::Mat3 => 9,
        Type::Mat4 => 16,
    }
}

pub fn type_name(t: Type) -> &'static str {
    match t {
        Type::Scalar => "SCALAR",
        Type::Vec2 => "VEC2",
        Type::Vec3 => "VEC3",
        Type::Vec4 => "VEC4",
        Type::Mat2 => "MAT2",
        Type::Mat3 => "MAT3",
        Type::Mat4 => "MAT4",
    }
}

/// Byte layout of one element: offsets of its components (matrix columns of 1- and 2-byte
/// components are padded to 4 bytes, as the spec requires).
fn component_offsets(t: Type, c: ComponentType) -> (Vec<usize>, usize) {
    let size = component_size(c);
    let (cols, rows) = match t {
        Type::Mat2 => (2, 2),
        Type::Mat3 => (3, 3),
        Type::Mat4 => (4, 4),
        other => (1, type_dims(other)),
    };
    let col_stride = if cols > 1 {
        (rows * size).div_ceil(4) * 4
    } else {
        rows * size
    };
    let mut offsets = Vec::with_capacity(cols * rows);
    for col in 0..cols {
        for row in 0..rows {
            offsets.push(col * col_stride + row * size);
        }
    }
    (offsets, cols * col_stride)
}

fn decode(bytes: &[u8], c: ComponentType, normalized: bool) -> f32 {
    match c {
        ComponentType::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
        ComponentType::U32 => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f32,
        ComponentType::I8 => {
            let v = bytes[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U8 => {
            let v = bytes[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        ComponentType::I16 => {
            let v = i16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U16 => {
            let v = u16::from_le_bytes([bytes[0], bytes[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
    }
}

fn decode_uint(bytes: &[u8], c: ComponentType) -> u32 {
    match c {
        ComponentType::U8 => bytes[0] as u32,
        ComponentType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as u32,
        _ => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
    }
}

/// Decoded accessor data: `count` elements, their components flattened.
pub struct Data<T> {
    /// Shared: an accessor used by many primitives is decoded once (see `import`).
    pub values: std::rc::Rc<[T]>,
    pub count: usize,
}

/// A validated byte window: `count` elements of `elem_size` bytes, `stride` apart.
struct Window<'a> {
    bytes: &'a [u8],
    stride: usize,
}

/// Where elements sit in a buffer view: `count` elements of `size` bytes from `offset`;
/// `packed` ignores the view's stride (sparse data is always tightly packed).
struct Elements {
    view: usize,
    offset: usize,
    count: usize,
    size: usize,
    packed: bool,
}

fn view_window<'a>(
    root: &Root,
    buffers: &'a [Vec<u8>],
    e: Elements,
    err: &dyn Fn(String) -> GltfError,
) -> Result<Window<'a>, GltfError> {
    let Elements {
        view: view_index,
        offset,
        count,
        size: elem_size,
        packed: tightly_packed,
    } = e;
    let view = root
        .buffer_views
        .get(view_index)
        .ok_or_else(|| err(format!("buffer view {view_index} does not exist")))?;
    let buffer_index = view.buffer.value();
    let buffer = buffers.get(buffer_index).ok_or_else(|| {
        err(format!(
            "buffer view {view_index}: buffer {buffer_index} does not exist"
        ))
    })?;
    let view_offset = view.byte_offset.map_or(0, |o| o.0) as usize;
    let view_len = view.byte_length.0 as usize;
    let view_end = view_offset
        .checked_add(view_len)
        .filter(|&e| e <= buffer.len())
        .ok_or_else(|| {
            err(format!(
                "buffer view {view_index} (bytes {view_offset}..{}) runs past buffer {buffer_index} ({} bytes)",
                view_offset.saturating_add(view_len),
                buffer.len()
            ))
        })?;
    let stride = match view.byte_stride {
        Some(s) if !tightly_packed => s.0,
        _ => elem_size,
    };
    if stride < elem_size {
        return Err(err(format!(
            "buffer view {view_index}: byte stride {stride} is smaller than the element size {elem_size}"
        )));
    }
    let needed = if count == 0 {
        0
    } else {
        (count - 1) * stride + elem_size
    };
    if offset.checked_add(needed).is_none_or(|e| e > view_len) {
        return Err(err(format!(
            "{count} elements of {elem_size} bytes (stride {stride}) from offset {offset} need {} bytes, but buffer view {view_index} has {view_len}",
            offset.saturating_add(needed)
        )));
    }
    Ok(Window {
        bytes: &buffer[view_offset + offset..view_end],
        stride,
    })
}

/// Reads an accessor as `f32` components (normalized integers decoded per the spec).
pub fn read_f32(
    root: &Root,
    buffers: &[Vec<u8>],
    index: usize,
    expect: &Expect,
) -> Result<Data<f32>, GltfError> {
    read_generic(root, buffers, index, expect, decode)
}

/// Reads an accessor of unsigned integers (indices, joints).
pub fn read_u32(
    root: &Root,
    buffers: &[Vec<u8>],
    index: usize,
    expect: &Expect,
) -> Result<Data<u32>, GltfError> {
    read_generic(root, buffers, index, expect, |b, c, _| decode_uint(b, c))
}

/// Checks that accessor `index` exists, has an allowed type and a sane count; returns
/// (element count, components per element) without reading any data.
pub fn check(root: &Root, index: usize, expect: &Expect) -> Result<(usize, usize), GltfError> {
    let err = |reason: String| GltfError::Accessor {
        index,
        usage: expect.usage.to_string(),
        reason,
    };
    let acc = root
        .accessors
        .get(index)
        .ok_or_else(|| err("does not exist".into()))?;
    let (Checked::Valid(t), Checked::Valid(ct)) = (acc.type_, acc.component_type) else {
        return Err(err("has an invalid type or component type".into()));
    };
    let c = ct.0;
    if !expect.types.contains(&t) {
        let allowed: Vec<_> = expect.types.iter().map(|&t| type_name(t)).collect();
        return Err(err(format!(
            "is {}, expected {}",
            type_name(t),
            allowed.join(" or ")
        )));
    }
    if !expect.components.contains(&(c, acc.normalized)) {
        return Err(err(format!(
            "component type {c:?}{} is not allowed here",
            if acc.normalized { " (normalized)" } else { "" }
        )));
    }
    if acc.count.0 > MAX_COUNT {
        return Err(err(format!(
            "claims {} elements (limit {MAX_COUNT})",
            acc.count.0
        )));
    }
    Ok((acc.count.0 as usize, type_dims(t)))
}

fn read_generic<T: Copy + Default>(
    root: &Root,
    buffers: &[Vec<u8>],
    index: usize,
    expect: &Expect,
    decode_one: impl Fn(&[u8], ComponentType, bool) -> T,
) -> Result<Data<T>, GltfError> {
    let err = |reason: String| GltfError::Accessor {
        index,
        usage: expect.usage.to_string(),
        reason,
    };
    let (count, dims) = check(root, index, expect)?;
    let acc = &root.accessors[index];
    let (Checked::Valid(t), Checked::Valid(ct)) = (acc.type_, acc.component_type) else {
        return Err(err("has an invalid type or component type".into()));
    };
    let c = ct.0;
    let (offsets, elem_size) = component_offsets(t, c);
    let csize = component_size(c);
    let mut values = vec![T::default(); count * dims];
    if let Some(view) = acc.buffer_view {
        let offset = acc.byte_offset.map_or(0, |o| o.0) as usize;
        if !offset.is_multiple_of(csize) {
            return Err(err(format!(
                "byte offset {offset} is not a multiple of the component size {csize}"
            )));
        }
        let elements = Elements {
            view: view.value(),
            offset,
            count,
            size: elem_size,
            packed: false,
        };
        let w = view_window(root, buffers, elements, &err)?;
        for e in 0..count {
            let base = e * w.stride;
            for (k, &o) in offsets.iter().enumerate() {
                values[e * dims + k] =
                    decode_one(&w.bytes[base + o..base + o + csize], c, acc.normalized);
            }
        }
    }
    if let Some(sparse) = &acc.sparse {
        let n = sparse.count.0 as usize;
        if n as u64 > acc.count.0 {
            return Err(err(format!(
                "sparse count {n} exceeds the accessor count {count}"
            )));
        }
        let Checked::Valid(ic) = sparse.indices.component_type else {
            return Err(err("sparse indices have an invalid component type".into()));
        };
        let ic = ic.0;
        if !matches!(
            ic,
            ComponentType::U8 | ComponentType::U16 | ComponentType::U32
        ) {
            return Err(err("sparse indices must be unsigned integers".into()));
        }
        let isize_ = component_size(ic);
        let indices = Elements {
            view: sparse.indices.buffer_view.value(),
            offset: sparse.indices.byte_offset.0 as usize,
            count: n,
            size: isize_,
            packed: true,
        };
        let iw = view_window(root, buffers, indices, &err)?;
        let value_elements = Elements {
            view: sparse.values.buffer_view.value(),
            offset: sparse.values.byte_offset.0 as usize,
            count: n,
            size: elem_size,
            packed: true,
        };
        let vw = view_window(root, buffers, value_elements, &err)?;
        let mut prev: Option<usize> = None;
        for s in 0..n {
            let target = decode_uint(&iw.bytes[s * isize_..(s + 1) * isize_], ic) as usize;
            if target >= count {
                return Err(err(format!(
                    "sparse index {s} is {target}, past the {count} elements"
                )));
            }
            if prev.is_some_and(|p| target <= p) {
                return Err(err(format!(
                    "sparse indices are not strictly increasing at {s}"
                )));
            }
            prev = Some(target);
            let base = s * elem_size;
            for (k, &o) in offsets.iter().enumerate() {
                values[target * dims + k] =
                    decode_one(&vw.bytes[base + o..base + o + csize], c, acc.normalized);
            }
        }
    }
    // Without a buffer view or sparse data the spec says zeros: that is what `values` holds.
    Ok(Data {
        values: values.into(),
        count,
    })
}
