//! Conversions between Python objects and the Rust library's types: numpy arrays of values in
//! [0, 1], action masks, and JSON-like data (for parameter overrides, which
//! `tdfalcon::overrides` merges).
//!
//! **Arrays.** Any object `numpy.asarray` accepts is taken: float32 arrays are read as they
//! are; every other real dtype (float64, float16, integers, bool) is converted to float64,
//! checked, then rounded to float32. Complex, object and string arrays are a `TypeError`. Every
//! value must be finite and in [0, 1] (a `ValueError` naming the element otherwise), checked
//! before rounding, so `1.0000001` in float64 is refused rather than rounded to 1.

use numpy::prelude::*;
use numpy::{Element, PyArray1, PyArrayDyn, PyUntypedArray};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

/// Values of a 1-D or 2-D array, row-major, with its shape.
#[derive(Debug, Clone)]
pub struct Matrix {
    /// The values, row after row.
    pub data: Vec<f32>,
    /// Number of rows; `None` for a 1-D array (one sample).
    pub rows: Option<usize>,
    /// Elements per row (the length of a 1-D array).
    pub cols: usize,
}

impl Matrix {
    /// Row `i` (the whole vector for a 1-D array).
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// How many samples: the rows of a 2-D array, 1 for a 1-D array.
    pub fn samples(&self) -> usize {
        self.rows.unwrap_or(1)
    }
}

fn numpy(py: Python<'_>) -> PyResult<Bound<'_, PyModule>> {
    py.import("numpy")
}

/// `numpy.asarray(obj)` with a real dtype, else a `TypeError`.
fn real_array<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    let py = obj.py();
    let array = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let converted = numpy(py)?.call_method1("asarray", (obj,)).map_err(|e| {
                PyValueError::new_err(format!("{what}: cannot be read as an array: {e}"))
            })?;
            converted.cast_into::<PyUntypedArray>().map_err(|_| {
                PyTypeError::new_err(format!("{what}: numpy.asarray did not give an array"))
            })?
        }
    };
    let kind = array.dtype().kind();
    if !matches!(kind, b'f' | b'i' | b'u' | b'b') {
        return Err(PyTypeError::new_err(format!(
            "{what}: dtype {} is not a real number type (use float32 or float64)",
            array.dtype()
        )));
    }
    Ok(array)
}

fn index_text(flat: usize, shape: &[usize]) -> String {
    match shape {
        [_, cols] if *cols > 0 => format!("[{}, {}]", flat / cols, flat % cols),
        _ => format!("[{flat}]"),
    }
}

fn check_unit(value: f64, flat: usize, shape: &[usize], what: &str) -> PyResult<()> {
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{what}{}: value {value} is not a finite number in [0, 1]",
            index_text(flat, shape)
        )))
    }
}

/// Read an array of values in [0, 1] with `ndim` in `1..=max_ndim` (see the module docs).
pub fn unit_array(obj: &Bound<'_, PyAny>, what: &str, max_ndim: usize) -> PyResult<Matrix> {
    let array = real_array(obj, what)?;
    let shape = array.shape().to_vec();
    if shape.is_empty() || shape.len() > max_ndim {
        let expected = if max_ndim == 1 {
            "a 1-D array".to_string()
        } else {
            "a 1-D array (one sample) or a 2-D array (a batch, one sample a row)".to_string()
        };
        return Err(PyValueError::new_err(format!(
            "{what}: expected {expected}, got shape {shape:?}"
        )));
    }
    let data: Vec<f32> = if let Ok(a) = array.cast::<PyArrayDyn<f32>>() {
        let ro = a.readonly();
        let view = ro.as_array();
        let mut out = Vec::with_capacity(view.len());
        for (i, &v) in view.iter().enumerate() {
            check_unit(f64::from(v), i, &shape, what)?;
            out.push(v);
        }
        out
    } else {
        let as64 = match array.cast::<PyArrayDyn<f64>>() {
            Ok(a) => a.clone(),
            Err(_) => array
                .call_method1("astype", ("float64",))?
                .cast_into::<PyArrayDyn<f64>>()
                .map_err(|_| PyTypeError::new_err(format!("{what}: cannot convert to float64")))?,
        };
        let ro = as64.readonly();
        let view = ro.as_array();
        let mut out = Vec::with_capacity(view.len());
        for (i, &v) in view.iter().enumerate() {
            check_unit(v, i, &shape, what)?;
            out.push(v as f32);
        }
        out
    };
    Ok(match shape[..] {
        [cols] => Matrix {
            data,
            rows: None,
            cols,
        },
        [rows, cols] => Matrix {
            data,
            rows: Some(rows),
            cols,
        },
        _ => unreachable!("ndim checked above"),
    })
}

/// A 1-D vector of values in [0, 1] (an observation).
pub fn unit_vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f32>> {
    let mut out = Vec::new();
    unit_vector_into(obj, what, &mut out)?;
    Ok(out)
}

/// The element types the per-step fast paths read in place.
#[derive(Clone, Copy, PartialEq, Eq)]
enum FastDtype {
    F32,
    F64,
    Bool,
    I8,
}

/// `obj` as a 1-D numpy array of native byte order with one of the [`FastDtype`]s, or
/// `None` (anything else goes the general way). Cheaper than trying `cast::<PyArray1<T>>()`
/// for each type in turn: one array check, then the dtype's number.
fn fast_array<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
) -> Option<(&'a Bound<'py, PyUntypedArray>, FastDtype)> {
    use numpy::npyffi::NPY_TYPES;
    let array = obj.cast::<PyUntypedArray>().ok()?;
    if array.ndim() != 1 {
        return None;
    }
    let dtype = array.dtype();
    if dtype.is_native_byteorder() == Some(false) {
        return None;
    }
    let num = dtype.num();
    let kind = [
        (NPY_TYPES::NPY_FLOAT, FastDtype::F32),
        (NPY_TYPES::NPY_DOUBLE, FastDtype::F64),
        (NPY_TYPES::NPY_BOOL, FastDtype::Bool),
        (NPY_TYPES::NPY_BYTE, FastDtype::I8),
    ]
    .into_iter()
    .find(|&(n, _)| n as i32 == num)?
    .1;
    Some((array, kind))
}

/// The values of a contiguous 1-D array that [`fast_array`] found to hold `T`s, read in place
/// (`None` for a strided or misaligned one, which the general path reads).
fn in_place<'a, T: Element>(array: &'a Bound<'_, PyUntypedArray>) -> Option<&'a [T]> {
    // SAFETY: `fast_array` checked that this is a 1-D array whose elements are `T`s: its
    // dtype is `T`'s (number and native byte order, what numpy's own typed cast checks), or
    // bool read as `i8` (same size, and any byte is a valid `i8`). The slice is only read,
    // and copied out before control returns to Python, with the GIL held throughout and no
    // Python call in between, so nothing can write to the array meanwhile: what numpy's own
    // safe `to_vec` relies on. This skips numpy's dynamic borrow tracking (a hash-map insert
    // and remove per array), which cost more than the rest of reading an 18-wide observation.
    unsafe { array.cast_unchecked::<PyArray1<T>>().as_slice() }.ok()
}

/// Whether every value is finite and in [0, 1] (one pass without branches to mispredict;
/// the caller finds and names a bad value with [`check_unit`]).
#[inline]
fn all_unit<T: Copy + Into<f64>>(values: &[T]) -> bool {
    values
        .iter()
        .fold(true, |ok, &v| ok & (0.0..=1.0).contains(&v.into()))
}

/// The error [`check_unit`] gives for the first bad value (there is one).
#[cold]
fn first_non_unit<T: Copy + Into<f64>>(values: &[T], what: &str) -> PyErr {
    let shape = [values.len()];
    values
        .iter()
        .enumerate()
        .find_map(|(i, &v)| check_unit(v.into(), i, &shape, what).err())
        .unwrap_or_else(|| PyValueError::new_err(format!("{what}: a value is not in [0, 1]")))
}

/// [`unit_vector`] into `out`, whose capacity is reused (a caller that keeps `out` allocates
/// nothing once it is warm). float32 and float64 arrays, 1-D and contiguous, are read in
/// place; anything else takes the general path of [`unit_array`], with the same checks and
/// messages. `out` holds garbage after an error.
pub fn unit_vector_into(obj: &Bound<'_, PyAny>, what: &str, out: &mut Vec<f32>) -> PyResult<()> {
    out.clear();
    match fast_array(obj) {
        Some((array, FastDtype::F32)) => {
            if let Some(values) = in_place::<f32>(array) {
                if !all_unit(values) {
                    return Err(first_non_unit(values, what));
                }
                out.extend_from_slice(values);
                return Ok(());
            }
        }
        Some((array, FastDtype::F64)) => {
            if let Some(values) = in_place::<f64>(array) {
                if !all_unit(values) {
                    return Err(first_non_unit(values, what));
                }
                out.extend(values.iter().map(|&v| v as f32));
                return Ok(());
            }
        }
        _ => {}
    }
    let matrix = unit_array(obj, what, 1)?;
    out.extend_from_slice(&matrix.data);
    Ok(())
}

/// An action mask: `None` means every action is feasible; otherwise a 1-D array of `count`
/// booleans (bool, or integers / floats that are 0 or 1).
pub fn mask(obj: Option<&Bound<'_, PyAny>>, count: usize, what: &str) -> PyResult<Vec<bool>> {
    let mut out = Vec::new();
    mask_into(obj, count, what, &mut out)?;
    Ok(out)
}

fn mask_shape_error(what: &str, count: usize, shape: &[usize]) -> PyErr {
    PyValueError::new_err(format!(
        "{what}: expected a 1-D array of {count} entries (one per action), got shape {shape:?}"
    ))
}

fn not_boolean(what: &str, i: usize, v: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{what}[{i}]: value {v} is not a boolean (0 or 1)"))
}

/// The bytes of a contiguous 1-D array that [`fast_array`] found to hold one-byte elements
/// (bool, int8), read in place.
fn bytes_in_place<'a>(array: &'a Bound<'_, PyUntypedArray>) -> Option<&'a [u8]> {
    // Read as `i8` (any byte is one), not as `bool`, which a bool array viewed from other
    // bytes could make invalid; see `in_place` for why reading in place is sound.
    let signed = in_place::<i8>(array)?;
    // SAFETY: `i8` and `u8` have the same size, alignment and validity.
    Some(unsafe { std::slice::from_raw_parts(signed.as_ptr().cast::<u8>(), signed.len()) })
}

/// [`mask`] into `out`, whose capacity is reused. bool and int8 arrays (Gymnasium's masks),
/// 1-D and contiguous, are read in place (`astype` costs more than the rest of an `act`);
/// anything else is converted to float64 first. `out` holds garbage after an error.
pub fn mask_into(
    obj: Option<&Bound<'_, PyAny>>,
    count: usize,
    what: &str,
    out: &mut Vec<bool>,
) -> PyResult<()> {
    out.clear();
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        out.resize(count, true);
        return Ok(());
    };
    let bytes = match fast_array(obj) {
        Some((array, FastDtype::I8)) => bytes_in_place(array).map(|b| (b, true)),
        Some((array, FastDtype::Bool)) => bytes_in_place(array).map(|b| (b, false)),
        _ => None,
    };
    if let Some((bytes, signed)) = bytes {
        if bytes.len() != count {
            return Err(mask_shape_error(what, count, &[bytes.len()]));
        }
        for (i, &v) in bytes.iter().enumerate() {
            match v {
                0 | 1 => out.push(v == 1),
                _ if signed => return Err(not_boolean(what, i, v as i8)),
                // A bool array holding another byte (a view of other data): read as numpy does.
                _ => out.push(true),
            }
        }
        return Ok(());
    }
    let array = real_array(obj, what)?;
    let shape = array.shape().to_vec();
    if shape != [count] {
        return Err(mask_shape_error(what, count, &shape));
    }
    let as64 = array
        .call_method1("astype", ("float64",))?
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{what}: cannot convert to float64")))?;
    let ro = as64.readonly();
    for (i, &v) in ro.as_array().iter().enumerate() {
        if v == 0.0 || v == 1.0 {
            out.push(v == 1.0);
        } else {
            return Err(not_boolean(what, i, v));
        }
    }
    Ok(())
}

/// The deepest nesting [`py_to_json`] follows (parameters and sweep cells nest a few levels):
/// a value that contains itself, or is nested deeper, is an error rather than a recursion that
/// exhausts the stack.
pub const MAX_JSON_DEPTH: usize = 64;

/// A Python value as JSON (None, bool, int, float, str, dict with str keys, list, tuple, and
/// numpy scalars); `path` names the value in error messages. Nesting deeper than
/// [`MAX_JSON_DEPTH`] (a dict or list that contains itself, say) is a `ValueError`.
pub fn py_to_json(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    to_json_within(obj, path, 0)
}

fn to_json_within(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
    if depth > MAX_JSON_DEPTH {
        return Err(PyValueError::new_err(format!(
            "{}: nested more than {MAX_JSON_DEPTH} levels deep (does it contain itself?)",
            if path.is_empty() { "the value" } else { path }
        )));
    }
    let py_to_json = |v: &Bound<'_, PyAny>, here: &str| to_json_within(v, here, depth + 1);
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
        return Err(PyValueError::new_err(format!(
            "{path}: integer {obj} is too large"
        )));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let Ok(key) = k.extract::<String>() else {
                return Err(PyTypeError::new_err(format!(
                    "{path}: keys must be strings, got {}",
                    k.repr()?
                )));
            };
            let here = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            map.insert(key, py_to_json(&v, &here)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(py_to_json(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // numpy arrays as the lists (or, 0-d, the scalars) they hold.
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        return py_to_json(&array.call_method0("tolist")?, path);
    }
    // numpy scalars and other numbers (np.float32, np.int64, np.bool_, ...).
    let type_name = obj.get_type().name()?.to_string();
    if type_name == "bool_" || type_name == "bool" {
        if let Ok(b) = obj.extract::<bool>() {
            return Ok(Value::Bool(b));
        }
    }
    if let Ok(i) = obj
        .call_method0("__index__")
        .and_then(|i| i.extract::<i64>())
    {
        return Ok(Value::from(i));
    }
    if let Ok(f) = obj.extract::<f64>() {
        return Number::from_f64(f)
            .map(Value::Number)
            .ok_or_else(|| PyValueError::new_err(format!("{path}: {f} is not a finite number")));
    }
    Err(PyTypeError::new_err(format!(
        "{path}: cannot use a value of type {type_name} as a parameter"
    )))
}

/// JSON as Python objects (dicts, lists, str, int, float, bool, None).
pub fn json_to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, json_to_py(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// Write every non-integer number of `value` with the shortest decimal that gives back the
/// same `f32` (parameters are `f32` in Rust: `0.1` rather than `0.10000000149011612`).
pub fn shortest_f32(value: &mut Value) {
    match value {
        Value::Number(n) if n.is_f64() => {
            if let Some(f) = n.as_f64() {
                let short: f64 = format!("{}", f as f32).parse().unwrap_or(f);
                if let Some(m) = Number::from_f64(short) {
                    *n = m;
                }
            }
        }
        Value::Array(items) => items.iter_mut().for_each(shortest_f32),
        Value::Object(map) => map.values_mut().for_each(shortest_f32),
        _ => {}
    }
}

/// An environment's raw action mask read as `numpy.asarray(mask).astype(bool)` reads it
/// (what `FalconObservation` passes on: any nonzero entry is feasible), into `out`; row `row`
/// of a `(copies, actions)` array when `row` is given. bool and int8 arrays are read in place.
pub fn truthy_mask_into(
    obj: &Bound<'_, PyAny>,
    row: Option<usize>,
    count: usize,
    what: &str,
    out: &mut Vec<bool>,
) -> PyResult<()> {
    out.clear();
    let wanted = |len: usize| match row {
        None => Some(0..len),
        Some(r) => Some(r * count..(r + 1) * count).filter(|range| range.end <= len),
    };
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        let ndim_fits = array.ndim() == if row.is_some() { 2 } else { 1 };
        let shape_fits = ndim_fits && array.shape().last() == Some(&count);
        if shape_fits && array.is_c_contiguous() {
            let dtype = array.dtype();
            let byte = dtype.itemsize() == 1 && matches!(dtype.kind(), b'b' | b'i' | b'u');
            if byte {
                // SAFETY: a C-contiguous array of one-byte elements; read as bytes (any byte
                // is a valid u8), copied out before control returns to Python (see
                // `in_place`).
                let flat = unsafe { array.cast_unchecked::<PyArrayDyn<u8>>() };
                if let Ok(bytes) = unsafe { flat.as_slice() } {
                    if let Some(range) = wanted(bytes.len()) {
                        out.extend(bytes[range].iter().map(|&b| b != 0));
                        return Ok(());
                    }
                }
            }
        }
    }
    let as_bool = obj
        .py()
        .import("numpy")?
        .call_method1("asarray", (obj,))?
        .call_method1("astype", ("bool",))?;
    let as_bool = match row {
        None => as_bool,
        Some(r) => as_bool
            .get_item(r)
            .map_err(|_| PyValueError::new_err(format!("{what}: no row for copy {r}")))?,
    };
    mask_into(Some(&as_bool), count, what, out)
}
