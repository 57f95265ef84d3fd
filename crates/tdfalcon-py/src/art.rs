//! `tdfalcon.FusionART`: a fusion ART network with any number of channels.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use serde_json::{Map, Value};
use tdfalcon::art::{
    ArtError, ChannelParams, FusionArt, FusionArtParams, MatchTracking, SearchOptions,
};
use tdfalcon::overrides::with_overrides;

use crate::convert::{Matrix, json_to_py, py_to_json, shortest_f32, unit_array, unit_vector};
use crate::errors::value_error;

/// A network error: a bad node index as `IndexError`, everything else as `ValueError`.
pub fn art_error(e: ArtError) -> PyErr {
    match e {
        ArtError::NoSuchNode { .. } => PyIndexError::new_err(e.to_string()),
        other => value_error(other),
    }
}

/// A Python index (negative counts from the end) checked against `count`.
pub fn py_index(index: isize, count: usize, what: &str) -> PyResult<usize> {
    let resolved = if index < 0 {
        index + count as isize
    } else {
        index
    };
    if resolved < 0 || resolved as usize >= count {
        let plural = if count == 1 { "" } else { "s" };
        return Err(PyIndexError::new_err(format!(
            "{what} {index} does not exist (there {} {count} {what}{plural})",
            if count == 1 { "is" } else { "are" }
        )));
    }
    Ok(resolved as usize)
}

/// Per-channel inputs of one call: one sample (1-D arrays) or a batch (2-D arrays, one
/// sample a row, every present channel with the same number of rows).
pub struct Inputs {
    channels: Vec<Option<Matrix>>,
    batch: Option<usize>,
}

impl Inputs {
    /// Read `obj`: a list or tuple with one entry per channel, each an array or `None` (the
    /// channel is left out).
    pub fn parse(obj: &Bound<'_, PyAny>, count: usize) -> PyResult<Self> {
        if !(obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>()) {
            return Err(PyTypeError::new_err(format!(
                "inputs must be a list or tuple with one entry per channel (an array, or None \
                 to leave the channel out), got {}",
                obj.get_type().name()?
            )));
        }
        let items: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        if items.len() != count {
            return Err(value_error(ArtError::ChannelCount {
                expected: count,
                got: items.len(),
            }));
        }
        let mut channels = Vec::with_capacity(count);
        let mut batch: Option<Option<usize>> = None;
        for (k, item) in items.iter().enumerate() {
            if item.is_none() {
                channels.push(None);
                continue;
            }
            let m = unit_array(item, &format!("inputs[{k}]"), 2)?;
            match batch {
                None => batch = Some(m.rows),
                Some(rows) if rows == m.rows => {}
                Some(rows) => {
                    let describe = |r: Option<usize>| match r {
                        None => "a single sample (1-D)".to_string(),
                        Some(n) => format!("a batch of {n} rows"),
                    };
                    return Err(PyValueError::new_err(format!(
                        "inputs[{k}] is {} but an earlier channel is {}: give every channel \
                         one sample, or every channel the same number of rows",
                        describe(m.rows),
                        describe(rows)
                    )));
                }
            }
            channels.push(Some(m));
        }
        Ok(Self {
            channels,
            batch: batch.flatten(),
        })
    }

    /// Rows of a batch, `None` for one sample.
    pub fn batch(&self) -> Option<usize> {
        self.batch
    }

    /// Number of samples.
    pub fn samples(&self) -> usize {
        self.batch.unwrap_or(1)
    }

    /// Sample `i` as a network input.
    pub fn sample(&self, i: usize) -> Vec<Option<&[f32]>> {
        self.channels
            .iter()
            .map(|c| c.as_ref().map(|m| m.row(i)))
            .collect()
    }
}

/// Build the channel parameters from the constructor's arguments (see [`PyFusionArt::new`]).
fn channel_params(
    channels: Option<&Bound<'_, PyAny>>,
    widths: Option<Vec<usize>>,
    keyword: [(&str, Option<&Bound<'_, PyAny>>); 4],
) -> PyResult<Vec<ChannelParams>> {
    let mut objects = channel_objects(channels, widths)?;
    apply_keywords(&mut objects, keyword)?;
    let count = objects.len();
    let any_gamma = objects.iter().any(|o| o.contains_key("gamma"));
    let share = if count == 0 { 0.0 } else { 1.0 / count as f32 };
    objects
        .into_iter()
        .enumerate()
        .map(|(k, mut object)| {
            let width = object
                .remove("width")
                .ok_or_else(|| PyValueError::new_err(format!("channel {k}: `width` is missing")))?;
            let width: usize = serde_json::from_value(width).map_err(|e| {
                PyValueError::new_err(format!("channel {k}: parameter `width`: {e}"))
            })?;
            // The defaults are the Rust library's (ChannelParams::new), γ an equal share.
            let base = ChannelParams::new(width).gamma(if any_gamma { 0.0 } else { share });
            with_overrides(&base, Value::Object(object))
                .map_err(|e| PyValueError::new_err(format!("channel {k}: {e}")))
        })
        .collect()
}

/// The channels as parameter objects: from `channels` (dicts or widths) or from `widths`.
fn channel_objects(
    channels: Option<&Bound<'_, PyAny>>,
    widths: Option<Vec<usize>>,
) -> PyResult<Vec<Map<String, Value>>> {
    Ok(match (channels, widths) {
        (Some(_), Some(_)) => {
            return Err(PyValueError::new_err(
                "give the channels either as `channels` (a list of dicts) or as `widths` (with \
                 keyword lists), not both",
            ));
        }
        (None, None) => {
            return Err(PyValueError::new_err(
                "a fusion ART network needs channels: pass `channels=[{\"width\": ...}, ...]` \
                 or `widths=[...]`",
            ));
        }
        (None, Some(widths)) => widths
            .into_iter()
            .map(|w| {
                let mut m = Map::new();
                m.insert("width".into(), Value::from(w));
                m
            })
            .collect(),
        (Some(list), None) => {
            if !(list.is_instance_of::<PyList>() || list.is_instance_of::<PyTuple>()) {
                return Err(PyTypeError::new_err(
                    "`channels` must be a list of dicts (width, alpha, beta, gamma, vigilance) \
                     or of widths",
                ));
            }
            let mut out = Vec::new();
            for (k, item) in list.try_iter()?.enumerate() {
                let item = item?;
                match py_to_json(&item, &format!("channels[{k}]"))? {
                    Value::Object(m) => out.push(m),
                    Value::Number(n) => {
                        let mut m = Map::new();
                        m.insert("width".into(), Value::Number(n));
                        out.push(m);
                    }
                    other => {
                        return Err(PyTypeError::new_err(format!(
                            "channels[{k}]: expected a dict of parameters or a width, got {other}"
                        )));
                    }
                }
            }
            out
        }
    })
}

/// Put the keyword parameters (a scalar for every channel, or one value per channel) into the
/// channel objects; a parameter given both ways is an error.
fn apply_keywords(
    objects: &mut [Map<String, Value>],
    keyword: [(&str, Option<&Bound<'_, PyAny>>); 4],
) -> PyResult<()> {
    let count = objects.len();
    for (name, value) in keyword {
        let Some(value) = value.filter(|v| !v.is_none()) else {
            continue;
        };
        let values = match py_to_json(value, name)? {
            Value::Array(items) => {
                if items.len() != count {
                    return Err(PyValueError::new_err(format!(
                        "`{name}` has {} entries, the network has {count} channels",
                        items.len()
                    )));
                }
                items
            }
            scalar => vec![scalar; count],
        };
        for (k, (object, v)) in objects.iter_mut().zip(values).enumerate() {
            if object.insert(name.to_string(), v).is_some() {
                return Err(PyValueError::new_err(format!(
                    "channel {k}: `{name}` is given both in `channels` and as a keyword"
                )));
            }
        }
    }
    Ok(())
}

fn options_of<'a>(
    vigilance: &'a Option<Vec<f32>>,
    in_choice: &'a Option<Vec<bool>>,
) -> SearchOptions<'a> {
    SearchOptions {
        vigilance: vigilance.as_deref(),
        in_choice: in_choice.as_deref(),
        ..SearchOptions::default()
    }
}

/// A fusion ART network with any number of input channels (docs/concepts/fusion-art.md §1).
///
/// ```python
/// net = tdfalcon.FusionART(widths=[4, 2], gamma=[0.5, 0.5], vigilance=[0.8, 0.0])
/// net = tdfalcon.FusionART([{"width": 4, "alpha": 0.1, "gamma": 0.5, "vigilance": 0.8},
///                         {"width": 2, "gamma": 0.5}])
/// ```
///
/// Channel parameters (defaults): `width` (required), `alpha` (0.1), `beta` (1.0, fast
/// learning), `gamma` (an equal share of 1 when no channel gives one, else 0; they must sum
/// to 1) and `vigilance` (0.0). `tracked_channel` (0) is the channel match tracking raises,
/// `match_tracking_epsilon` (0.001) the step.
///
/// Inputs are a list with one entry per channel: an array of values in [0, 1] of the channel's
/// width, or `None` to leave the channel out. 1-D arrays are one sample; 2-D arrays (every
/// present channel with the same number of rows) are a batch, and the results come as an
/// array or list, one per row.
#[pyclass(name = "FusionART", module = "tdfalcon")]
pub struct PyFusionArt {
    net: FusionArt,
}

impl PyFusionArt {
    /// Wrap a network.
    pub fn from_network(net: FusionArt) -> Self {
        Self { net }
    }

    fn channel(&self, channel: isize) -> PyResult<usize> {
        py_index(channel, self.net.channel_count(), "channel")
    }

    fn node(&self, node: isize) -> PyResult<usize> {
        py_index(node, self.net.node_count(), "node")
    }
}

#[pymethods]
impl PyFusionArt {
    /// Build a network from a list of channel dicts, or from `widths` and keyword lists
    /// (each keyword a scalar for every channel or a list with one value per channel).
    #[new]
    #[pyo3(signature = (
        channels=None, *, widths=None, alpha=None, beta=None, gamma=None, vigilance=None,
        tracked_channel=0, match_tracking_epsilon=0.001
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        channels: Option<&Bound<'_, PyAny>>,
        widths: Option<Vec<usize>>,
        alpha: Option<&Bound<'_, PyAny>>,
        beta: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
        vigilance: Option<&Bound<'_, PyAny>>,
        tracked_channel: usize,
        match_tracking_epsilon: f32,
    ) -> PyResult<Self> {
        let channels = channel_params(
            channels,
            widths,
            [
                ("alpha", alpha),
                ("beta", beta),
                ("gamma", gamma),
                ("vigilance", vigilance),
            ],
        )?;
        let widths: Vec<usize> = channels.iter().map(|c| c.width).collect();
        tdfalcon::limits::check_widths(&widths).map_err(PyValueError::new_err)?;
        let params = FusionArtParams {
            channels,
            tracked_channel,
            match_tracking_epsilon,
        }
        .check()
        .map_err(value_error)?;
        Ok(Self {
            net: FusionArt::new(params),
        })
    }

    /// Number of committed nodes.
    #[getter]
    fn node_count(&self) -> usize {
        self.net.node_count()
    }

    /// Number of channels.
    #[getter]
    fn channel_count(&self) -> usize {
        self.net.channel_count()
    }

    /// The width of every channel.
    #[getter]
    fn widths(&self) -> Vec<usize> {
        self.net
            .params()
            .channels()
            .iter()
            .map(|c| c.width)
            .collect()
    }

    /// The parameters: `{"channels": [{width, alpha, beta, gamma, vigilance}, ...],
    /// "tracked_channel": ..., "match_tracking_epsilon": ...}`.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut value = serde_json::to_value(self.net.params()).map_err(value_error)?;
        shortest_f32(&mut value);
        json_to_py(py, &value)
    }

    /// Learn `inputs` (one sample or a batch, presented in order): resonance search with
    /// match tracking, then template learning in the resonating node or a new node. Returns
    /// the node index (an int64 array for a batch). `vigilance` (one value per channel)
    /// replaces the baselines; `in_choice` (one bool per channel) leaves channels out of the
    /// choice function while still matching them. `match_tracking=False` only resets a
    /// failing node (with one channel and complement-coded inputs, `tdfalcon.complement_code`,
    /// this is textbook fuzzy ART). An input leaving out every channel is a `ValueError`.
    #[pyo3(signature = (inputs, vigilance=None, in_choice=None, match_tracking=true))]
    fn learn<'py>(
        &mut self,
        py: Python<'py>,
        inputs: &Bound<'py, PyAny>,
        vigilance: Option<Vec<f32>>,
        in_choice: Option<Vec<bool>>,
        match_tracking: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inputs = Inputs::parse(inputs, self.net.channel_count())?;
        let options = SearchOptions {
            match_tracking: if match_tracking {
                MatchTracking::On
            } else {
                MatchTracking::Off
            },
            ..options_of(&vigilance, &in_choice)
        };
        let mut nodes = Vec::with_capacity(inputs.samples());
        for i in 0..inputs.samples() {
            let p = self
                .net
                .present(&inputs.sample(i), &options)
                .map_err(art_error)?;
            nodes.push(p.node as i64);
        }
        match inputs.batch() {
            None => Ok(nodes[0].into_pyobject(py)?.into_any()),
            Some(_) => Ok(PyArray1::from_vec(py, nodes).into_any()),
        }
    }

    /// Commit a new node whose weights are `inputs` (channels left out stay all ones),
    /// without a search. Returns its index (an int64 array for a batch).
    fn commit<'py>(
        &mut self,
        py: Python<'py>,
        inputs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inputs = Inputs::parse(inputs, self.net.channel_count())?;
        let mut nodes = Vec::with_capacity(inputs.samples());
        for i in 0..inputs.samples() {
            nodes.push(self.net.commit(&inputs.sample(i)).map_err(art_error)? as i64);
        }
        match inputs.batch() {
            None => Ok(nodes[0].into_pyobject(py)?.into_any()),
            Some(_) => Ok(PyArray1::from_vec(py, nodes).into_any()),
        }
    }

    /// The best node for `inputs` that meets the vigilances (the baselines, or `vigilance`,
    /// one value per channel) on every present channel: the largest choice value, ties to the
    /// lowest index; no match tracking, no learning. `None` when no node qualifies (a list of
    /// results for a batch).
    #[pyo3(signature = (inputs, vigilance=None, in_choice=None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        inputs: &Bound<'py, PyAny>,
        vigilance: Option<Vec<f32>>,
        in_choice: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inputs = Inputs::parse(inputs, self.net.channel_count())?;
        let options = options_of(&vigilance, &in_choice);
        let mut winners: Vec<Option<usize>> = Vec::with_capacity(inputs.samples());
        for i in 0..inputs.samples() {
            let w = self
                .net
                .best_match(&inputs.sample(i), &options)
                .map_err(art_error)?;
            winners.push(w.map(|w| w.node));
        }
        match inputs.batch() {
            None => Ok(winners[0].into_pyobject(py)?.into_any()),
            Some(_) => Ok(PyList::new(py, winners)?.into_any()),
        }
    }

    /// The choice value `T_j` of every node for `inputs` (float32, shape `(nodes,)`, or
    /// `(rows, nodes)` for a batch).
    fn choice_values<'py>(
        &self,
        py: Python<'py>,
        inputs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inputs = Inputs::parse(inputs, self.net.channel_count())?;
        let nodes = self.net.node_count();
        let mut all = Vec::with_capacity(inputs.samples() * nodes);
        for i in 0..inputs.samples() {
            all.extend(
                self.net
                    .choice_values(&inputs.sample(i))
                    .map_err(art_error)?,
            );
        }
        match inputs.batch() {
            None => Ok(PyArray1::from_vec(py, all).into_any()),
            Some(rows) => {
                let a = Array2::from_shape_vec((rows, nodes), all).map_err(value_error)?;
                Ok(a.into_pyarray(py).into_any())
            }
        }
    }

    /// The match values `m_node^k = |x^k ∧ w^k| / |x^k|` of one node for one sample, one per
    /// channel (`None` for channels left out).
    fn match_values(&self, node: isize, inputs: &Bound<'_, PyAny>) -> PyResult<Vec<Option<f32>>> {
        let node = self.node(node)?;
        let inputs = Inputs::parse(inputs, self.net.channel_count())?;
        if inputs.batch().is_some() {
            return Err(PyValueError::new_err(
                "match_values takes one sample (1-D arrays), not a batch",
            ));
        }
        self.net
            .match_values(node, &inputs.sample(0))
            .map_err(art_error)
    }

    /// A node's read-out onto a channel, `x ∧ w_node^channel` (paper equation 7); without
    /// `x`, the node's weights.
    #[pyo3(signature = (node, channel, x=None))]
    fn readout<'py>(
        &self,
        py: Python<'py>,
        node: isize,
        channel: isize,
        x: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let node = self.node(node)?;
        let channel = self.channel(channel)?;
        let x = match x.filter(|x| !x.is_none()) {
            Some(x) => unit_vector(x, "x")?,
            None => vec![1.0; self.net.params().channels()[channel].width],
        };
        let out = self.net.readout(node, channel, &x).map_err(art_error)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// A node's weights on one channel (a float32 copy).
    fn weights<'py>(
        &self,
        py: Python<'py>,
        node: isize,
        channel: isize,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let node = self.node(node)?;
        let channel = self.channel(channel)?;
        let w = self.net.weights(node, channel).map_err(art_error)?;
        Ok(PyArray1::from_vec(py, w))
    }

    /// Every node's weights on one channel: a float32 array of shape `(nodes, width)`.
    fn weights_array<'py>(
        &self,
        py: Python<'py>,
        channel: isize,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let channel = self.channel(channel)?;
        weights_array(py, &self.net, channel)
    }

    /// The network as JSON (parameters and weights), for [`FusionART.from_json`].
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.net).map_err(value_error)
    }

    /// A network from [`FusionART.to_json`]'s text (checked: parameters, shapes, ranges).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        serde_json::from_str(text)
            .map(|net| Self { net })
            .map_err(|e| PyValueError::new_err(format!("invalid network JSON: {e}")))
    }

    /// A copy of the network.
    fn copy(&self) -> Self {
        Self {
            net: self.net.clone(),
        }
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyDict>) -> Self {
        self.copy()
    }

    /// Pickle support (through the JSON form).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let json = slf
            .try_borrow()
            .map_err(|_| {
                pyo3::exceptions::PyRuntimeError::new_err(
                    "the network is in use by another call (another thread?)",
                )
            })?
            .to_json()?;
        Ok((slf.get_type().getattr("from_json")?, (json,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "FusionART(widths={:?}, nodes={})",
            self.widths(),
            self.net.node_count()
        )
    }
}

/// Every node's weights on `channel` as a `(nodes, width)` float32 array.
pub fn weights_array<'py>(
    py: Python<'py>,
    net: &FusionArt,
    channel: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let width = net.params().channels()[channel].width;
    let nodes = net.node_count();
    let mut data = Vec::with_capacity(nodes * width);
    for j in 0..nodes {
        data.extend(net.weights(j, channel).map_err(art_error)?);
    }
    let a = Array2::from_shape_vec((nodes, width), data).map_err(value_error)?;
    Ok(a.into_pyarray(py))
}
