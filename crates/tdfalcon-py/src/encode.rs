//! `NativeEncoder`: Gymnasium observations (numpy arrays, ints, tuples, dicts) to FALCON's
//! complement-coded state vector, in Rust, with the bytes of the Python `SpaceEncoder` that
//! describes it (`tdfalcon/spaces.py`, the reference). The training loops hand it the raw
//! observation of every step, so a step costs no numpy call.
//!
//! The arithmetic is numpy's: values read as float64 (or int64 for categorical parts), a
//! `Box` element `u = (x - low) / (high - low)` in float64, clipped to [0, 1], then `u` and
//! `1 - u` rounded to float32. Contiguous float32 / float64 / int64 arrays and Python ints are
//! read in place; anything else is converted by `numpy.ascontiguousarray(value, dtype=...)`,
//! the conversion (and the errors) of the reference's `numpy.asarray`.
//!
//! A batch (the observations of a vector environment, one row per copy) is read row by row:
//! every part is an array whose first axis is the copy.

use numpy::npyffi::NPY_TYPES;
use numpy::prelude::*;
use numpy::{Element, PyArray1, PyUntypedArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyInt, PyTuple};

/// How one part of the observation is coded.
enum Coding {
    /// Numeric elements: `(u, 1 - u)` each.
    Box { low: Vec<f64>, span: Vec<f64> },
    /// One categorical attribute per element: one-hot each (`offsets` into the part).
    Categorical {
        sizes: Vec<i64>,
        starts: Vec<i64>,
        offsets: Vec<usize>,
    },
    /// 0 / 1 elements: `(b, 1 - b)` each.
    Binary,
}

/// One part of the observation that is not a container.
struct Part {
    /// The keys (`Tuple` indices, `Dict` keys) from the observation to the part.
    path: Vec<Py<PyAny>>,
    /// The path as the reference writes it in messages.
    place: String,
    /// Where its elements start in the state vector.
    offset: usize,
    /// Its attributes' names.
    names: Vec<String>,
    coding: Coding,
}

impl Part {
    /// Elements read from the observation (one per name).
    fn len(&self) -> usize {
        self.names.len()
    }
}

/// Encodes observations of one Gymnasium space into the state vector (the native form of a
/// `tdfalcon.SpaceEncoder`, which makes it: `SpaceEncoder(space).native`).
#[pyclass(name = "NativeEncoder", module = "tdfalcon", frozen)]
pub struct PyEncoder {
    parts: Vec<Part>,
    width: usize,
    /// What it was made from (for pickling).
    spec: Py<PyAny>,
}

/// Which element type a numpy array holds, for the in-place reads.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Dtype {
    F32,
    F64,
    I64,
}

/// `obj` as a numpy array of native byte order holding `f32`, `f64` or `i64`.
fn typed_array<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
) -> Option<(&'a Bound<'py, PyUntypedArray>, Dtype)> {
    let array = obj.cast::<PyUntypedArray>().ok()?;
    let dtype = array.dtype();
    if dtype.is_native_byteorder() == Some(false) {
        return None;
    }
    let num = dtype.num();
    [
        (NPY_TYPES::NPY_FLOAT, Dtype::F32),
        (NPY_TYPES::NPY_DOUBLE, Dtype::F64),
        (NPY_TYPES::NPY_LONG, Dtype::I64),
        (NPY_TYPES::NPY_LONGLONG, Dtype::I64),
    ]
    .into_iter()
    .find(|&(n, _)| n as i32 == num)
    .filter(|&(_, d)| d != Dtype::I64 || dtype.itemsize() == 8)
    .map(|(_, d)| (array, d))
}

/// The elements of one observation (flattened in C order), or of row `row` of a batch (the
/// first axis the copies), of an array [`typed_array`] found to hold `T`s, appended to `out`
/// through `convert`; `None` when the array has no row per copy, or is neither C-contiguous
/// nor of at most two axes (the caller converts it then).
fn read_elements<T: Element + Copy, U>(
    array: &Bound<'_, PyUntypedArray>,
    source: Source,
    out: &mut Vec<U>,
    convert: impl Fn(T) -> U,
) -> Option<()> {
    let shape = array.shape();
    let strides = array.strides();
    // SAFETY: `typed_array` checked the dtype (`T`'s number, size and native byte order).
    // Every offset read below is within the array: an index below its shape along each axis
    // times that axis' stride, from its data pointer (numpy's layout of any array; a
    // C-contiguous array's elements follow each other). Reads are unaligned and copied out
    // before control returns to Python (the GIL held, no Python call in between), as in
    // `convert::in_place`.
    let data = unsafe { (*array.as_array_ptr()).fields.data as *const u8 };
    let at = |offset: isize| unsafe { data.offset(offset).cast::<T>().read_unaligned() };
    match (source, shape.len()) {
        (Source::One, 0) => out.push(convert(at(0))),
        (Source::One, 1) => out.extend((0..shape[0] as isize).map(|j| convert(at(j * strides[0])))),
        (Source::Row { row, n }, 1) if shape[0] == n => {
            out.push(convert(at(row as isize * strides[0])))
        }
        (Source::Row { row, n }, 2) if shape[0] == n => {
            let base = row as isize * strides[0];
            out.extend((0..shape[1] as isize).map(|j| convert(at(base + j * strides[1]))));
        }
        (Source::Row { n, .. }, _) if shape.first() != Some(&n) => return None,
        _ if array.is_c_contiguous() => {
            let len: usize = shape.iter().product();
            let (start, count) = match source {
                Source::One => (0, len),
                Source::Row { row, n } => (row * (len / n), len / n),
            };
            let item = std::mem::size_of::<T>() as isize;
            out.extend((start..start + count).map(|j| convert(at(j as isize * item))));
        }
        _ => return None,
    }
    Some(())
}

/// Where a value is read from: one observation, or row `row` of a batch of `n`.
#[derive(Clone, Copy)]
pub enum Source {
    /// The observation itself.
    One,
    /// Row `row` of a batch of `n` (every part's first axis is the copy).
    Row {
        /// The copy.
        row: usize,
        /// How many copies the batch holds.
        n: usize,
    },
}

impl PyEncoder {
    /// Width of the state vector.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Encode `obs` (one observation, or a row of a batch) into `out`; returns how many
    /// `Box` values were clipped to their bounds. `out` holds garbage after an error.
    pub fn encode_into(
        &self,
        obs: &Bound<'_, PyAny>,
        source: Source,
        out: &mut Vec<f32>,
        scratch: &mut Scratch,
    ) -> PyResult<u64> {
        out.clear();
        out.resize(self.width, 0.0);
        let mut clipped = 0;
        for part in &self.parts {
            let mut value = obs.clone();
            for key in &part.path {
                value = value.get_item(key.bind(obs.py()))?;
            }
            let at = &mut out[part.offset..];
            clipped += match &part.coding {
                Coding::Box { low, span } => {
                    encode_box(&value, source, scratch, part, low, span, at)?
                }
                Coding::Binary => {
                    let b = reals(&value, source, scratch)?.unwrap_or_default();
                    if b.len() != part.len() || !b.iter().all(|&v| v == 0.0 || v == 1.0) {
                        return Err(not_binary(&value, source, part));
                    }
                    for (i, &b) in b.iter().enumerate() {
                        at[2 * i] = b as f32;
                        at[2 * i + 1] = (1.0 - b) as f32;
                    }
                    0
                }
                Coding::Categorical {
                    sizes,
                    starts,
                    offsets,
                } => {
                    let k = integers(&value, source, scratch)?;
                    let outside = || {
                        let shown = match source {
                            Source::One => value.repr(),
                            Source::Row { row, .. } => value.get_item(row).and_then(|v| v.repr()),
                        };
                        PyValueError::new_err(format!(
                            "{}observation {} is not in the space of {}",
                            copy_prefix(source),
                            shown.map_or_else(|_| "?".into(), |r| r.to_string()),
                            part.names.join(", ")
                        ))
                    };
                    // One value stands for every element (numpy broadcasts it against the
                    // starts in the reference).
                    if k.len() != part.len() && k.len() != 1 {
                        return Err(outside());
                    }
                    for j in 0..part.len() {
                        let v = if k.len() == 1 { k[0] } else { k[j] };
                        let k = v.wrapping_sub(starts[j]);
                        if !(0..sizes[j]).contains(&k) {
                            return Err(outside());
                        }
                        at[offsets[j] + k as usize] = 1.0;
                    }
                    0
                }
            };
        }
        Ok(clipped)
    }
}

/// `"copy i: "` for a row of a batch (the copy of the vector environment), else nothing.
fn copy_prefix(source: Source) -> String {
    match source {
        Source::One => String::new(),
        Source::Row { row, .. } => format!("copy {row}: "),
    }
}

fn not_binary(value: &Bound<'_, PyAny>, source: Source, part: &Part) -> PyErr {
    let shown = match source {
        Source::One => value.repr(),
        Source::Row { row, .. } => value.get_item(row).and_then(|v| v.repr()),
    };
    PyValueError::new_err(format!(
        "{}observation {} is not binary for {}",
        copy_prefix(source),
        shown.map_or_else(|_| "?".into(), |r| r.to_string()),
        part.names.join(", ")
    ))
}

/// Buffers the reads convert into (kept by the caller, so that a warm step allocates nothing).
#[derive(Default)]
pub struct Scratch {
    reals: Vec<f64>,
    integers: Vec<i64>,
}

/// A `Box` part of an observation into `at`, complement coded; returns how many values were
/// clipped into the box.
fn encode_box(
    value: &Bound<'_, PyAny>,
    source: Source,
    scratch: &mut Scratch,
    part: &Part,
    low: &[f64],
    span: &[f64],
    at: &mut [f32],
) -> PyResult<u64> {
    let x = reals(value, source, scratch)?;
    let x = match x {
        Some(x) if x.len() == part.len() => x,
        _ => {
            let got = x.map_or_else(
                || "no row per copy".to_string(),
                |x| format!("{} elements", x.len()),
            );
            return Err(PyValueError::new_err(format!(
                "{}observation part {} has {got}, expected {}",
                copy_prefix(source),
                part.place,
                part.len()
            )));
        }
    };
    if let Some(i) = x.iter().position(|v| v.is_nan()) {
        return Err(PyValueError::new_err(format!(
            "{}observation value of `{}` is NaN",
            copy_prefix(source),
            part.names[i]
        )));
    }
    let mut clipped = 0;
    for (i, ((&x, &low), &span)) in x.iter().zip(low).zip(span).enumerate() {
        let u = (x - low) / span;
        clipped += u64::from(!(0.0..=1.0).contains(&u));
        let u = u.clamp(0.0, 1.0);
        at[2 * i] = u as f32;
        at[2 * i + 1] = (1.0 - u) as f32;
    }
    Ok(clipped)
}

/// The float64 values of a numeric part (its elements flattened, or a row's); `None` for a
/// batch whose first axis is not the copies.
fn reals<'s>(
    value: &Bound<'_, PyAny>,
    source: Source,
    scratch: &'s mut Scratch,
) -> PyResult<Option<&'s [f64]>> {
    let out = &mut scratch.reals;
    let read = |value: &Bound<'_, PyAny>, out: &mut Vec<f64>| -> Option<()> {
        out.clear();
        let (array, dtype) = typed_array(value)?;
        match dtype {
            Dtype::F32 => read_elements::<f32, f64>(array, source, out, f64::from),
            Dtype::F64 => read_elements::<f64, f64>(array, source, out, |v| v),
            Dtype::I64 => read_elements::<i64, f64>(array, source, out, |v| v as f64),
        }
    };
    if read(value, out).is_some() {
        return Ok(Some(&scratch.reals));
    }
    let converted = ascontiguous(value, "float64")?;
    Ok(read(&converted, out).map(|()| &scratch.reals[..]))
}

/// The int64 values of a categorical part.
fn integers<'s>(
    value: &Bound<'_, PyAny>,
    source: Source,
    scratch: &'s mut Scratch,
) -> PyResult<&'s [i64]> {
    let out = &mut scratch.integers;
    out.clear();
    if let Source::One = source {
        if value.is_exact_instance_of::<PyInt>() {
            if let Ok(v) = value.extract::<i64>() {
                out.push(v);
                return Ok(&scratch.integers);
            }
        }
    }
    let read = |value: &Bound<'_, PyAny>, out: &mut Vec<i64>| -> Option<()> {
        out.clear();
        match typed_array(value)? {
            (array, Dtype::I64) => read_elements::<i64, i64>(array, source, out, |v| v),
            _ => None,
        }
    };
    if read(value, out).is_some() {
        return Ok(&scratch.integers);
    }
    let converted = ascontiguous(value, "int64")?;
    if read(&converted, out).is_some() {
        return Ok(&scratch.integers);
    }
    // A batch without a row per copy: as many values as none (refused by the caller).
    out.clear();
    Ok(&scratch.integers)
}

/// `numpy.ascontiguousarray(value, dtype=dtype)`.
fn ascontiguous<'py>(value: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = value.py();
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", dtype)?;
    py.import("numpy")?
        .getattr("ascontiguousarray")?
        .call((value,), Some(&kwargs))
}

#[pymethods]
impl PyEncoder {
    /// Made from the parts of a `SpaceEncoder`: a list of `(kind, path, offset, names,
    /// extra)`, `kind` `"box"` (`extra` = `(low, high)`, float lists), `"categorical"`
    /// (`extra` = `(sizes, starts)`) or `"binary"` (`extra` = `None`).
    #[new]
    fn new(spec: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut parts = Vec::new();
        let mut width = 0;
        for item in spec.try_iter()? {
            let item = item?;
            let (kind, path, offset, names, extra): (
                String,
                Bound<'_, PyTuple>,
                usize,
                Vec<String>,
                Bound<'_, PyAny>,
            ) = item.extract()?;
            let n = names.len();
            let (coding, part_width) = match kind.as_str() {
                "box" => {
                    let (low, high): (Vec<f64>, Vec<f64>) = extra.extract()?;
                    if low.len() != n || high.len() != n {
                        return Err(PyValueError::new_err(
                            "NativeEncoder: one (low, high) per box element",
                        ));
                    }
                    let span = low.iter().zip(&high).map(|(l, h)| h - l).collect();
                    (Coding::Box { low, span }, 2 * n)
                }
                "categorical" => {
                    let (sizes, starts): (Vec<i64>, Vec<i64>) = extra.extract()?;
                    if sizes.len() != n || starts.len() != n || sizes.iter().any(|&s| s < 1) {
                        return Err(PyValueError::new_err(
                            "NativeEncoder: one size >= 1 and start per categorical element",
                        ));
                    }
                    let mut offsets = Vec::with_capacity(n);
                    let mut at = 0usize;
                    for &s in &sizes {
                        offsets.push(at);
                        at += s as usize;
                    }
                    (
                        Coding::Categorical {
                            sizes,
                            starts,
                            offsets,
                        },
                        at,
                    )
                }
                "binary" => (Coding::Binary, 2 * n),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "NativeEncoder: unknown part kind `{other}`"
                    )));
                }
            };
            if offset != width {
                return Err(PyValueError::new_err(format!(
                    "NativeEncoder: part at offset {offset}, expected {width}"
                )));
            }
            let keys: Vec<Py<PyAny>> = path.iter().map(Bound::unbind).collect();
            let place = if keys.is_empty() {
                "(the observation)".to_string()
            } else {
                path.iter()
                    .map(|k| k.str().map(|s| s.to_string()))
                    .collect::<PyResult<Vec<_>>>()?
                    .join("/")
            };
            parts.push(Part {
                path: keys,
                place,
                offset,
                names,
                coding,
            });
            width += part_width;
        }
        Ok(Self {
            parts,
            width,
            spec: spec.clone().unbind(),
        })
    }

    /// Width of the state vector.
    #[getter(width)]
    fn width_py(&self) -> usize {
        self.width
    }

    /// `(state, clipped)`: the state vector (float32) of one observation and how many `Box`
    /// values were clipped to their bounds.
    fn encode<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, u64)> {
        let mut out = Vec::new();
        let clipped = self.encode_into(obs, Source::One, &mut out, &mut Scratch::default())?;
        Ok((PyArray1::from_vec(py, out), clipped))
    }

    /// `(states, clipped)` of a batch of `n` observations (a vector environment's, every part
    /// with the copies on its first axis): a `(n, width)` float32 array and a list of counts.
    fn encode_batch<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        n: usize,
    ) -> PyResult<(Bound<'py, PyAny>, Vec<u64>)> {
        let mut all = Vec::with_capacity(n * self.width);
        let mut counts = Vec::with_capacity(n);
        let mut row_buf = Vec::new();
        let mut scratch = Scratch::default();
        for row in 0..n {
            counts.push(self.encode_into(
                obs,
                Source::Row { row, n },
                &mut row_buf,
                &mut scratch,
            )?);
            all.extend_from_slice(&row_buf);
        }
        let flat = PyArray1::from_vec(py, all);
        Ok((flat.reshape([n, self.width])?.into_any(), counts))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let spec = slf.get().spec.bind(slf.py()).clone();
        Ok((slf.get_type().into_any(), (spec,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "NativeEncoder(parts={}, width={})",
            self.parts.len(),
            self.width
        )
    }
}
