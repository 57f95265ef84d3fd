"""The native module: fusion ART, the TD-FALCON agent, schemas and the minefield, in Rust.

Type stubs with the documentation of every name; the classes carry the same docstrings at run
time. Everything here is re-exported by ``tdfalcon`` (the sweep helpers are used by
``tdfalcon.sweep``).
"""

import sys
from os import PathLike
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

if sys.version_info >= (3, 11):
    from typing import Unpack
else:
    from typing_extensions import Unpack

__version__: str

ArrayLike = npt.ArrayLike
Channel = Union[int, Literal["state", "action", "reward"]]
Inputs = Sequence[Optional[ArrayLike]]
RuleSource = Union[str, "PathLike[str]"]
StrPath = Union[str, "PathLike[str]"]

Preset = Literal["default", "paper", "java-lineage", "knowledge", "trust"]
"""The parameter presets (concepts §2.4): the project's measured defaults, the paper read
literally, the Java-lineage combination, the defaults with the knowledge mechanisms, and the
knowledge preset with rule trust and decision tracking (for rules of unknown quality)."""

RuleSetName = Literal["p1", "n", "p2", "h", "w"]
"""The rule sets shipped in ``rules/`` (case-insensitive)."""

class ChannelOverrides(TypedDict, total=False):
    """The parameters of one channel of the agent's network (concepts §1)."""

    alpha: float
    """Choice parameter α > 0."""
    beta: float
    """Learning rate β in [0, 1] (1: fast learning)."""
    gamma: float
    """Contribution γ in [0, 1]; the three channels' sum to 1."""
    vigilance: float
    """Baseline vigilance ρ̄ in [0, 1]."""

class TdOverrides(TypedDict, total=False):
    """The temporal-difference update (concepts §2.3): ``td={...}``."""

    learning_rate: float
    """The TD learning rate α in [0, 1] (§2.3)."""
    discount: float
    """The discount factor γ in [0, 1]."""
    initial_q: float
    """The Q of a state and action no node answers for."""
    algorithm: Literal["q-learning", "sarsa"]
    """Q-learning or SARSA."""
    q_update: Literal["bounded", "bounded-both-ways", "unbounded-clamped"]
    """The Q update rule: the paper's bounded one (absorbing at Q = 1), bounded both ways, or unbounded and clamped to [0, 1]."""
    terminal_update: Literal["td", "direct"]
    """The target of a terminal transition: TD with max Q(s') = 0, or Q_new = r."""
    trace_decay: float
    """λ of eligibility traces in [0, 1]: each TD error also moves the Q of the episode's earlier nodes, k steps back by (γλ)^k of it (0: none)."""
    trace_cut: Literal["never", "watkins"]
    """Where the traces are cut within an episode: never, or at every action that was not an exploited decision (Watkins's Q(λ))."""
    learning_rate_schedule: Literal["constant", "visits", "sign-changes"]
    """α for every update, or per node max(learning_rate, 1/n), n one more than the node's updates (visits) or its TD error's sign changes (sign-changes, Kesten's rule) so far."""

class LearningOverrides(TypedDict, total=False):
    """What a learning presentation changes in the network: ``learning={...}``."""

    perfect_mismatch: Literal["commit-node", "overwrite-reward", "overwrite-node"]
    """Learning after a perfect mismatch (§1.7)."""
    reward_learning: Literal["fuzzy-and", "overwrite"]
    """How the resonating node's reward weights learn: fuzzy AND, or set to the new R."""
    reward_in_choice: bool
    """Whether the reward channel counts in the choice function of learning presentations."""
    credit_deciding_node: Literal["never", "terminal", "always"]
    """When the node that chose an exploited action also learns the TD target on its reward weights."""

class SelectionOverrides(TypedDict, total=False):
    """How the exploiting action and max Q(s') are found (§2.2): ``selection={...}``."""

    mode: Literal["direct-code-access", "per-action-evaluation", "direct-code-access-match-tracking"]
    """Direct code access (with or without match tracking) or per-action evaluation (§2.2)."""
    q_readout: Literal["first", "box-centre"]
    """How a node's Q is read from its reward weights: w₁, or the centre of its reward box."""
    per_action_action_vigilance: float
    """The action vigilance of per-action evaluation and of Q(s, a) reads (1: the winner holds the action)."""
    untried_actions: Literal["skipped", "initial-q"]
    """Per-action evaluation: leave out the actions no node answers for, or let them compete at ``td.initial_q`` with ties broken at random (a Q table's choice)."""

class PerformanceOverrides(TypedDict, total=False):
    """The performance search of direct code access (action selection and max Q(s')): its vigilances and coverage, ``performance={...}``."""

    state_vigilance: Optional[float]
    """The state vigilance of direct code access (the performance search); None: the state channel's baseline vigilance, that of the learning search."""
    action_vigilance: float
    """The action vigilance of direct code access."""
    reward_vigilance: float
    """The reward vigilance of direct code access (0.5: only nodes predicting success answer)."""
    coverage: float
    """The least share |S ∧ w| / |w| of its state box a state must cover for a node to answer."""

class ExplorationOverrides(TypedDict, total=False):
    """ε-greedy exploration and the knowledge-based ways of choosing an action (§7.2, §7.3): ``exploration={...}``."""

    epsilon_start: float
    """ε at the first trial."""
    epsilon_decay: float
    """ε decreases by this after every trial or step."""
    epsilon_floor: float
    """ε never goes below this."""
    epsilon_decay_unit: Literal["trial", "step"]
    """Whether ε decays after every trial or every step."""
    kind: Literal["epsilon", "epsilon-over-actions"]
    """The form of ε-greedy: explore with probability ε, or exploit with 1 − ε + ε/|A|."""
    choice: Literal["uniform", "knowledge-based"]
    """How an exploring step picks its action: uniformly, or knowledge-based (§7.2)."""
    fail_q: float
    """Knowledge-based exploration: an action predicted below this Q is avoided."""
    favourable_q: Optional[float]
    """Knowledge-based exploration: actions predicted at least this Q are preferred with the untried ones (None: only the untried)."""
    state_vigilance: float
    """Knowledge-based exploration: the state vigilance of its "similar situations" query (lower than the other searches')."""
    greedy_exploitation: bool
    """Follow an answering rule node with Q ≥ ``greedy_exploitation_q`` without exploring (§7.3)."""
    greedy_exploitation_q: float
    """The Q threshold of greedy exploitation."""

class KnowledgeOverrides(TypedDict, total=False):
    """How inserted rules take part in selection and learning (§7.4, §7.5): ``knowledge={...}``."""

    rule_match: Literal["input", "constrained"]
    """How a rule node's state match is computed in direct code access (vigilance adaptation, §7.4)."""
    rule_coverage: float
    """The least coverage of a rule node under ``rule_match = "constrained"`` (1: the state satisfies the antecedent)."""
    rule_learning_match: Literal["input", "constrained"]
    """How a rule node's state match is computed in learning presentations (rule refinement, §7.5)."""
    rule_state_learning_rate: Optional[float]
    """β of rule nodes' state templates (None: the state channel's β; 0 keeps a rule's box)."""
    rule_choice_bonus: float
    """Added to an answering rule node's choice value in direct code access, and to an answering trusted rule node's Q in per-action evaluation (≥ 1: rules decide over learned nodes)."""
    credit_advising_rules: bool
    """At a terminal transition, credit every rule node that advised the action taken (its antecedent held, its action was taken) with the target, as the deciding node is."""

class TrustOverrides(TypedDict, total=False):
    """Trust that follows evidence, and decision tracking: ``trust={...}``."""

    rule_trust: bool
    """Trust that follows evidence: a rule node whose decisions end in failure loses its say (greedy exploitation, knowledge-based exploration, its choice bonus)."""
    consistency: float
    """The consistency C in (0.5, 1) of rule trust: how much one label moves it."""
    prior: float
    """The labels' sum a rule starts with (its author's confidence, in labels)."""
    threshold: float
    """The least trust for a rule node to have a say."""
    success_reward: float
    """The least final reward of a trial that counts as a success for rule trust."""
    decision_tracking_rate: Optional[float]
    """Rate at which the node that decided moves its Q towards the TD target at non-terminal transitions (None: off)."""
    decision_tracking_rules: bool
    """Whether decision tracking also moves rule nodes."""
    evidence: Literal["outcome", "td-error", "alternatives"]
    """Rule trust's labels: each decision labelled by its trial's outcome, or by its own TD target, against the rule's Q (``"td-error"``) or against the best learned Q of another action in the state (``"alternatives"``); the last two for tasks without a success signal."""
    refutation_margin: float
    """Under ``evidence="td-error"``: how far below the rule node's Q a decision's TD target must fall to refute it."""
    refutation_rate: float
    """Under ``evidence="td-error"``: the fraction of refuted decisions at which a rule's trust neither rises nor falls."""

class SplitOverrides(TypedDict, total=False):
    """State splitting: ``split={...}``. A box is cut in two along one numeric attribute where its TD errors say the two parts differ; needs ``state["vigilance"] = 0``, ``performance["coverage"] = 1``, per-action evaluation with action vigilance 1, overwrite reward learning, reward vigilance 0 and a state of complement-coded numbers."""

    statistic: float
    """The Welch statistic a cut needs; 0 (the default) turns splitting off."""
    bins: int
    """Candidate cuts per attribute: the inner boundaries of this many equal bins of a box's side (2 to 64)."""
    interval: int
    """A node's cuts are tested every this many of its TD updates; each side of a cut needs as many."""
    narrowest: float
    """The narrowest bin, as a fraction of an attribute's range."""

class AgentOverrides(TypedDict, total=False):
    """Every keyword of ``TDFalcon(...)`` and ``agent_for(...)`` besides the preset and sizes.

    The same keys as the ``[agent]`` section of a ``tdfalcon`` configuration file: the
    channels, the match-tracking increment and the sections; each replaces the preset's
    value key by key. Their meaning is in the configuration reference and concepts §2.4 and
    §7. Each search has its own state vigilance: ``state["vigilance"]`` (the learning
    search), ``performance["state_vigilance"]`` (direct code access) and
    ``exploration["state_vigilance"]`` (knowledge-based exploration). The flat names of agent
    file format version 2 (``learning_rate=0.7`` for ``td={"learning_rate": 0.7}``) are still
    accepted, as deprecated aliases.
    """

    state: ChannelOverrides
    """The state channel (the tracked channel); its vigilance is the learning search's."""
    action: ChannelOverrides
    """The action channel."""
    reward: ChannelOverrides
    """The reward channel."""
    match_tracking_epsilon: float
    """The match-tracking increment ε (§1.4)."""
    td: TdOverrides
    """The temporal-difference update."""
    learning: LearningOverrides
    """What a learning presentation changes."""
    selection: SelectionOverrides
    """How actions and max Q(s') are found."""
    performance: PerformanceOverrides
    """The performance search of direct code access."""
    exploration: ExplorationOverrides
    """ε-greedy and knowledge-based exploration."""
    knowledge: KnowledgeOverrides
    """How inserted rules take part."""
    trust: TrustOverrides
    """Rule trust and decision tracking."""
    split: SplitOverrides
    """State splitting."""

class RulesError(ValueError):
    """Rule text that does not parse or check, or rules that contradict each other.

    The message lists every problem as the ``tdfalcon`` command prints it (file, line,
    column, the source line and a caret). When the text does not parse, the problems are
    also data.

    Attributes
    ----------
    errors : list of dict
        One ``{"file", "line", "column", "kind", "message"}`` per problem (line and column
        from 1; ``kind`` the Rust ``RuleErrorKind`` name, e.g. ``"UnknownValue"``).
    file : str
        The file (or name) of the first problem.
    line, column : int or None
        Where the first problem is.
    """

    errors: List[Dict[str, Any]]
    file: str
    line: Optional[int]
    column: Optional[int]

MAX_NETWORK_WIDTH: int
"""The widest channel a network (and so an agent's state or action channel) may have, in
elements; the constructors, ``load`` and ``pickle.loads`` all enforce it."""
MAX_AGENT_FILE_BYTES: int
"""The largest agent file ``TDFalcon.load`` reads, in bytes."""

class AgentFileError(ValueError):
    """An agent file whose content is wrong: truncated, corrupt (bad checksum, undecodable,
    trailing bytes), of another format or version, or holding an inconsistent agent. The
    message names the file and the problem."""

def rules_text(name: RuleSetName) -> str:
    """The text of a rule set shipped with the project (``rules/``).

    Parameters
    ----------
    name : str
        ``"p1"``: Table IV of the paper, the best move for each target bearing; ``"n"``:
        Table III, moving into an adjacent mine is worth 0; ``"p2"``: our reconstruction of
        the lost Table V, the second-best moves; ``"h"``: half of P1; ``"w"``: deliberately
        wrong rules, for the rule-integration benchmark. Case-insensitive.

    Returns
    -------
    str
        The rule file's text, ready for ``TDFalcon.insert_rules``.

    Raises
    ------
    ValueError
        For an unknown name.
    """

def complement_code(x: ArrayLike) -> npt.NDArray[np.float32]:
    """Complement coding (concepts §1): ``x`` followed by ``1 - x``.

    Parameters
    ----------
    x : array_like
        A 1-D array of values in [0, 1].

    Returns
    -------
    numpy.ndarray
        float32, twice the length of ``x``: the input form fuzzy ART needs so that
        categories are boxes.
    """

def minefield_schema() -> Dict[str, List[Tuple[str, str, Optional[List[str]]]]]:
    """The minefield's rule schema.

    Returns
    -------
    dict
        ``{"state": [(name, kind, values), ...], "action": [...]}``; ``kind`` is
        ``"numeric"`` (``values`` None) or ``"categorical"`` (the value names in encoding
        order).
    """

def minefield_config_toml(config: Union[str, Dict[str, Any]], *, schemes: Optional[List[str]] = None,
                          runs: Optional[int] = None, trials: Optional[int] = None,
                          seed: Optional[int] = None) -> str:
    """The whole configuration as TOML, preset and overrides resolved (what ``report.md``
    records). ``config`` is TOML text as ``tdfalcon experiment --config`` reads it, or a dict
    of the same shape; the keywords win over its ``[experiment]`` section."""

def minefield_experiment(config: Union[str, Dict[str, Any]], *, schemes: Optional[List[str]] = None,
                         runs: Optional[int] = None, trials: Optional[int] = None,
                         seed: Optional[int] = None) -> Dict[str, Any]:
    """The runs a configuration asks for, checked: ``schemes`` (names, in order), ``runs``,
    ``trials``, ``seed``, ``checkpoint``."""

def minefield_run(config: Union[str, Dict[str, Any]], scheme: str, run: int, *,
                  trials: Optional[int] = None, seed: Optional[int] = None) -> Dict[str, Any]:
    """Run ``run`` (0-based) of ``scheme`` of the experiment ``config`` describes, exactly as
    ``tdfalcon experiment`` runs it.

    Returns its checkpoints as columns: ``scheme``, ``run`` (1-based, as in ``curves.csv``),
    ``initial_nodes``, and the lists ``trial``, ``success_rate``, ``normalized_step`` (None
    for a window without a success), ``nodes``. ``trials`` and ``seed`` win over the
    configuration's, as the command's flags do.
    """

def sweep_run_seed(seed: int, run: int) -> int:
    """The seed of run ``run`` (0-based) of a Gymnasium sweep with sweep seed ``seed``.

    The agent seed of run ``run`` of ``tdfalcon experiment --seed SEED`` (SplitMix64 of the
    seed and the run index, nothing else), kept to 63 bits so that evaluation seeds stay
    valid.
    """

def minefield_curves_csv(runs: List[Dict[str, Any]]) -> str:
    """``curves.csv`` of runs of ``minefield_run``, as ``tdfalcon experiment`` writes it."""

def minefield_summary_csv(runs: List[Dict[str, Any]]) -> str:
    """``summary.csv`` of runs of ``minefield_run``, as ``tdfalcon experiment`` writes it."""

def minefield_report(config: Union[str, Dict[str, Any]], runs: List[Dict[str, Any]], out: Union[str, PathLike[str]], *,
                     command: str, wall_time: float, workers: int,
                     settings: Optional[Dict[str, Any]] = None) -> None:
    """Write the report of ``tdfalcon experiment`` into ``out``: ``curves.csv``,
    ``summary.csv``, the plots and ``report.md`` (which records ``config``, ``command``, the
    wall time and the worker count). ``settings`` (as ``minefield_experiment`` returns them)
    are those the runs were made with."""

class FusionART:
    """A fusion ART network with any number of input channels (concepts §1).

    Parameters
    ----------
    channels : sequence of int or dict, optional
        One entry per channel: its width, or a dict of ``width`` and any of ``alpha``,
        ``beta``, ``gamma``, ``vigilance``.
    widths : sequence of int, optional
        The channels' widths, instead of ``channels``.
    alpha, beta, gamma, vigilance : float or sequence of float, optional
        A value for every channel, or one per channel. Defaults: ``alpha`` 0.1, ``beta`` 1.0
        (fast learning), ``gamma`` an equal share of 1 when no channel gives one (they must
        sum to 1), ``vigilance`` 0.0.
    tracked_channel : int
        The channel whose vigilance match tracking raises.
    match_tracking_epsilon : float
        The step of match tracking.

    Notes
    -----
    Inputs are a list with one entry per channel: an array of values in [0, 1] of the
    channel's width, or ``None`` to leave the channel out. 1-D arrays are one sample; 2-D
    arrays (every present channel with the same number of rows) are a batch, and results
    come as an array or list, one per row.

    Examples
    --------
    >>> net = tdfalcon.FusionART(widths=[4, 2], gamma=[0.5, 0.5], vigilance=[0.8, 0.0])
    >>> net = tdfalcon.FusionART([{"width": 4, "gamma": 0.5, "vigilance": 0.8},
    ...                           {"width": 2, "gamma": 0.5}])
    """

    def __init__(
        self,
        channels: Optional[Sequence[Union[int, Dict[str, Any]]]] = None,
        *,
        widths: Optional[Sequence[int]] = None,
        alpha: Union[float, Sequence[float], None] = None,
        beta: Union[float, Sequence[float], None] = None,
        gamma: Union[float, Sequence[float], None] = None,
        vigilance: Union[float, Sequence[float], None] = None,
        tracked_channel: int = 0,
        match_tracking_epsilon: float = 0.001,
    ) -> None: ...
    @property
    def node_count(self) -> int:
        """Number of committed nodes."""
    @property
    def channel_count(self) -> int:
        """Number of channels."""
    @property
    def widths(self) -> List[int]:
        """The width of every channel."""
    @property
    def params(self) -> Dict[str, Any]:
        """The parameters: ``{"channels": [{width, alpha, beta, gamma, vigilance}, ...],
        "tracked_channel": ..., "match_tracking_epsilon": ...}``."""
    def learn(
        self,
        inputs: Inputs,
        vigilance: Optional[Sequence[float]] = None,
        in_choice: Optional[Sequence[bool]] = None,
        match_tracking: bool = True,
    ) -> Union[int, npt.NDArray[np.int64]]:
        """Learn one sample or a batch, presented in order (concepts §1.1–§1.6).

        Resonance search with match tracking, then template learning in the resonating node
        or a new node.

        Parameters
        ----------
        inputs : sequence of array_like or None
            One entry per channel (``None``: left out).
        vigilance : sequence of float, optional
            One value per channel, replacing the baselines.
        in_choice : sequence of bool, optional
            One per channel: ``False`` leaves a channel out of the choice function while
            still matching it.
        match_tracking : bool
            ``False`` only resets a failing node (with one channel and complement-coded
            inputs this is textbook fuzzy ART).

        Returns
        -------
        int or numpy.ndarray
            The node index (an int64 array for a batch).

        Raises
        ------
        ValueError
            For an input that leaves out every channel, or values outside [0, 1].
        """
    def commit(self, inputs: Inputs) -> Union[int, npt.NDArray[np.int64]]:
        """Commit a new node whose weights are ``inputs`` (channels left out stay all ones),
        without a search. Returns its index (an int64 array for a batch)."""
    def predict(
        self,
        inputs: Inputs,
        vigilance: Optional[Sequence[float]] = None,
        in_choice: Optional[Sequence[bool]] = None,
    ) -> Union[Optional[int], List[Optional[int]]]:
        """The best node for ``inputs`` that meets the vigilances on every present channel.

        The largest choice value, ties to the lowest index; no match tracking, no learning.
        ``vigilance`` (one value per channel) replaces the baselines. Returns ``None`` when no
        node qualifies (a list of results for a batch).
        """
    def choice_values(self, inputs: Inputs) -> npt.NDArray[np.float32]:
        """The choice value ``T_j`` of every node (concepts §1.1): float32 of shape
        ``(nodes,)``, or ``(rows, nodes)`` for a batch."""
    def match_values(self, node: int, inputs: Inputs) -> List[Optional[float]]:
        """The match values ``|x^k ∧ w^k| / |x^k|`` of one node for one sample, one per
        channel (``None`` for channels left out; concepts §1.3)."""
    def readout(self, node: int, channel: int, x: Optional[ArrayLike] = None) -> npt.NDArray[np.float32]:
        """A node's read-out onto a channel, ``x ∧ w`` (the paper's equation 7); without
        ``x``, the node's weights."""
    def weights(self, node: int, channel: int) -> npt.NDArray[np.float32]:
        """A node's weights on one channel (a float32 copy)."""
    def weights_array(self, channel: int) -> npt.NDArray[np.float32]:
        """Every node's weights on one channel: float32 of shape ``(nodes, width)``."""
    def to_json(self) -> str:
        """The network as JSON (parameters and weights), read back by ``from_json``."""
    @staticmethod
    def from_json(text: str) -> "FusionART":
        """A network from ``to_json``'s text (checked: parameters, shapes, ranges)."""
    def copy(self) -> "FusionART":
        """A copy of the network."""

class TDFalcon:
    """A TD-FALCON agent (concepts §2): a three-channel fusion ART network (state, action,
    reward) that learns Q values by temporal differences and takes IF-THEN rules.

    Parameters
    ----------
    preset : str
        The parameter set to start from (concepts §2.4): ``"default"``, ``"paper"``,
        ``"java-lineage"``, ``"knowledge"`` or ``"trust"``.
    state_width : int
        Width of the state channel (18 for the minefield).
    actions : int
        Number of actions (5 for the minefield).
    seed : int
        Seed of the agent's own random generator (PCG-64).
    **overrides
        Any parameter of the preset, as the ``[agent]`` section of a ``tdfalcon``
        configuration file sets it, with nested dicts for the ``state``, ``action`` and
        ``reward`` channels (see ``AgentOverrides``).

    Raises
    ------
    ValueError
        For an unknown preset, an unknown keyword or a value out of range, naming it.

    Examples
    --------
    >>> agent = tdfalcon.TDFalcon(preset="default", seed=1, terminal_update="direct",
    ...                           state={"vigilance": 0.2})
    """

    def __init__(
        self,
        preset: Preset = "default",
        *,
        state_width: int = 18,
        actions: int = 5,
        seed: int = 0,
        **overrides: Unpack[AgentOverrides],
    ) -> None: ...
    @staticmethod
    def preset_params(preset: Preset) -> Dict[str, Any]:
        """The parameters of a preset as a dict: the starting point of the keyword
        overrides."""
    @property
    def params(self) -> Dict[str, Any]:
        """The agent's parameters as a dict (the keys of ``AgentOverrides``)."""
    @property
    def metadata(self) -> Dict[str, str]:
        """The free-form metadata saved with the agent (a copy; ``preset`` is set at
        creation)."""
    @property
    def node_count(self) -> int:
        """Committed nodes."""
    @property
    def state_width(self) -> int:
        """Width of the state channel."""
    @property
    def action_count(self) -> int:
        """Number of actions."""
    @property
    def trials(self) -> int:
        """Trials finished (``end_trial`` calls)."""
    epsilon: float
    """The exploration rate ε; settable (a value in [0, 1])."""
    @property
    def network(self) -> FusionART:
        """A copy of the agent's network as a ``FusionART``."""
    @overload
    def act(self, obs: ArrayLike, action_mask: Optional[ArrayLike] = None, return_info: Literal[False] = False) -> int: ...
    @overload
    def act(self, obs: ArrayLike, action_mask: Optional[ArrayLike], return_info: Literal[True]) -> Tuple[int, Dict[str, Any]]: ...
    def act(self, obs: ArrayLike, action_mask: Optional[ArrayLike] = None, return_info: bool = False) -> Union[int, Tuple[int, Dict[str, Any]]]:
        """ε-greedy action selection among the feasible actions (concepts §2.2).

        Parameters
        ----------
        obs : array_like
            The state vector, values in [0, 1].
        action_mask : array_like, optional
            One bool per action (``None``: all feasible).
        return_info : bool
            Also say how the action was chosen.

        Returns
        -------
        int or (int, dict)
            The action; with ``return_info=True``, ``(action, {"choice": "explored" |
            "exploited" | "no-node", "node": int | None})``.
        """
    def greedy(self, obs: ArrayLike, action_mask: Optional[ArrayLike] = None) -> Optional[int]:
        """The greedy action among the feasible ones, or ``None`` when no node answers for
        the state. Draws no random number and learns nothing."""
    def q_values(self, obs: ArrayLike) -> npt.NDArray[np.float32]:
        """``Q(s, a)`` of every action by per-action evaluation (float32, one per action; the
        initial Q where no node answers)."""
    def learn(
        self,
        obs: ArrayLike,
        action: int,
        reward: float,
        next_obs: ArrayLike,
        terminated: bool,
        next_action_mask: Optional[ArrayLike] = None,
        next_action: Optional[int] = None,
        decided_by: Optional[int] = None,
    ) -> Dict[str, Any]:
        """Learn one transition (concepts §2.3).

        The TD target from ``reward`` and ``next_obs`` (not bootstrapped when
        ``terminated``), then a learning presentation of ``(obs, action, Q_new)``. Also ends
        the step (ε decays here when ``epsilon_decay_unit`` is ``"step"``).

        Parameters
        ----------
        obs, next_obs : array_like
            The states before and after.
        action : int
            The action taken in ``obs``.
        reward : float
            The reward, in [0, 1].
        terminated : bool
            Whether ``next_obs`` is terminal.
        next_action_mask : array_like, optional
            The feasibility in ``next_obs`` (``None``: all feasible).
        next_action : int, optional
            The action taken next, for SARSA.
        decided_by : int, optional
            The node whose exploited decision chose ``action`` (the ``"node"`` of
            ``act(..., return_info=True)``), which ``credit_deciding_node`` credits.

        Returns
        -------
        dict
            ``{"q_old", "q_new", "td_error", "node", "committed"}``.
        """
    def relearn(
        self,
        obs: ArrayLike,
        action: int,
        reward: float,
        next_obs: ArrayLike,
        terminated: bool,
        next_action_mask: Optional[ArrayLike] = None,
        next_action: Optional[int] = None,
    ) -> Dict[str, Any]:
        """Learn a stored transition again (experience replay; ``train(..., replay=k)``).

        The TD target from the network as it is now, then the learning presentation of
        ``(obs, action, Q_new)``, counted in the learning node's rate
        (``td.learning_rate_schedule``). Unlike ``learn`` it moves no eligibility trace,
        credits no deciding or advising node, labels no rule's trust and does not end the
        step (ε does not decay). The arguments are ``learn``'s, without ``decided_by``.

        Returns
        -------
        dict
            ``{"q_old", "q_new", "td_error", "node", "committed"}``.
        """
    def learn_value(self, obs: ArrayLike, action: int, q: float) -> Dict[str, Any]:
        """Learn a given value: a learning presentation of ``(obs, action, (q, 1 − q))``, as
        ``learn`` presents its TD target, for targets the caller works out (a Monte Carlo
        return, an n-step return, a value shared between agents).

        No TD target, traces, credit or trust label, and the step is not ended.

        Returns
        -------
        dict
            ``{"node", "committed"}``.

        Raises
        ------
        ValueError
            For ``q`` outside [0, 1] (or NaN), a state outside [0, 1] or an action out of range.
        """
    def begin_episode(self, obs: ArrayLike, action_mask: Optional[ArrayLike] = None) -> int:
        """Start an episode of the fused step: ``act(obs, action_mask)``, remembering the
        state, the action and the node that decided it for the ``step`` that follows.

        Returns the action. An episode still open is dropped (its last transition is not
        learned). The open episode is not part of the agent: ``copy`` keeps it, but a saved,
        pickled or loaded agent has none.

        Examples
        --------
        >>> action = agent.begin_episode(obs, info.get("action_mask"))
        >>> while action is not None:
        ...     obs, reward, terminated, truncated, info = env.step(action)
        ...     action = agent.step(reward, obs, terminated, truncated, info.get("action_mask"))
        >>> agent.end_trial()
        """
    def step(
        self,
        reward: float,
        next_obs: ArrayLike,
        terminated: bool,
        truncated: bool = False,
        next_action_mask: Optional[ArrayLike] = None,
    ) -> Optional[int]:
        """One step of the fused loop (see ``begin_episode``).

        The transition from the episode's last state and action, with ``reward``, into
        ``next_obs``: unless the episode ends here, first the ε-greedy action in ``next_obs``
        among ``next_action_mask``; then the transition is learned (with that action as the
        next one, for SARSA, and the node that decided the last action) and the step ended,
        as ``learn`` does. The same numbers as ``act`` followed by ``learn``, in one call.

        Returns
        -------
        int or None
            The action to take next, or ``None`` when the episode has ended (call
            ``end_trial`` then).

        Raises
        ------
        RuntimeError
            Without an open episode. A bad argument is an error that changes nothing.
        """
    def decay_epsilon(self) -> None:
        """Decrease ε by ``epsilon_decay``, never below ``epsilon_floor``."""
    def end_trial(self) -> None:
        """End a trial: count it and, when ε decays per trial, decay ε."""
    def run_episode(self, env: Any, seed: Optional[int] = None, learn: bool = True, max_steps: Optional[int] = None) -> Dict[str, Any]:
        """Run one episode in the Rust library's agent loop.

        ε-greedy with learning and ``end_trial`` when ``learn``; greedy otherwise (no random
        draw, nothing recorded: the agent is left unchanged; the lowest feasible action where
        no node answers).

        Parameters
        ----------
        env : gymnasium.Env
            A minefield (``tdfalcon.MinefieldEnv`` or the native ``Minefield``) runs entirely
            in Rust from the field of ``seed``; any other Gymnasium environment is driven
            through its ``reset(seed=seed)`` / ``step`` (observations and rewards in [0, 1],
            ``info["action_mask"]`` optional).
        seed : int, optional
            The episode's seed.
        learn : bool
            Learn (ε-greedy), or act greedily and learn nothing.
        max_steps : int, optional
            Truncate the episode after this many steps (``None``: only the environment
            ends it).

        Returns
        -------
        dict
            ``{"outcome", "success", "steps", "total_reward", "terminated", "truncated",
            "start_distance", "normalized_step"}``.
        """
    def insert_rules(
        self,
        rules: RuleSource,
        not_equal_margin: Optional[float] = None,
        later_wins: bool = False,
        name: Optional[str] = None,
        schema: Optional["Schema"] = None,
    ) -> Dict[str, Any]:
        """Insert IF-THEN rules (concepts §3.4), every vigilance at 1.

        Parameters
        ----------
        rules : str or os.PathLike
            A path (an ``os.PathLike``, or a string naming an existing file) or rule text.
        not_equal_margin : float, optional
            How numeric ``!= 1`` / ``!= 0`` translate (``!= 1`` becomes ``(0, m)``); by
            default the preset's (0.5 for ``default`` and ``knowledge``, the paper's 1 for
            ``paper`` and ``java-lineage``).
        later_wins : bool
            A contradicting later rule replaces the earlier one instead of refusing the set.
        name : str, optional
            Names the text in messages.
        schema : Schema, optional
            The attributes the rules are written against (the minefield's when ``None``).

        Returns
        -------
        dict
            ``{"committed": int, "rules": [{"label", "file", "line", "node", "committed"},
            ...], "superseded": [str, ...]}``.

        Raises
        ------
        RulesError
            Every problem of the text at once, or the contradictions; a refused insertion
            changes nothing.
        """
    @overload
    def extract_rules(
        self,
        as_list: Literal[False] = False,
        *,
        exact: bool = False,
        decimals: Optional[int] = None,
        dont_care_tolerance: float = 0.05,
        category_threshold: float = 0.5,
        zero_below: float = 0.001,
        widen_bounds: bool = False,
        states: Optional[Sequence[ArrayLike]] = None,
        action_masks: Optional[Sequence[ArrayLike]] = None,
        prune: bool = False,
        merge: bool = False,
        merge_reward_tolerance: float = 0.1,
        top: Optional[int] = None,
        schema: Optional["Schema"] = None,
    ) -> str: ...
    @overload
    def extract_rules(
        self,
        as_list: Literal[True],
        *,
        exact: bool = False,
        decimals: Optional[int] = None,
        dont_care_tolerance: float = 0.05,
        category_threshold: float = 0.5,
        zero_below: float = 0.001,
        widen_bounds: bool = False,
        states: Optional[Sequence[ArrayLike]] = None,
        action_masks: Optional[Sequence[ArrayLike]] = None,
        prune: bool = False,
        merge: bool = False,
        merge_reward_tolerance: float = 0.1,
        top: Optional[int] = None,
        schema: Optional["Schema"] = None,
    ) -> List[Dict[str, Any]]: ...
    def extract_rules(
        self,
        as_list: bool = False,
        *,
        exact: bool = False,
        decimals: Optional[int] = None,
        dont_care_tolerance: float = 0.05,
        category_threshold: float = 0.5,
        zero_below: float = 0.001,
        widen_bounds: bool = False,
        states: Optional[Sequence[ArrayLike]] = None,
        action_masks: Optional[Sequence[ArrayLike]] = None,
        prune: bool = False,
        merge: bool = False,
        merge_reward_tolerance: float = 0.1,
        top: Optional[int] = None,
        schema: Optional["Schema"] = None,
    ) -> Union[str, List[Dict[str, Any]]]:
        """Every node read back as a rule (concepts §3.5); ``N1`` is node 0.

        The options are those of ``tdfalcon rules extract``.

        Parameters
        ----------
        as_list : bool
            A list of ``{"node", "rule", "exact", "notes"}`` instead of a rule file's text
            (with ``states``: ``{"nodes", "rule", "decided"}``).
        exact : bool
            The exact form: numbers that translate back to the very same weights.
        decimals : int, optional
            Bounds and REWARD rounded to this (default 2; in the exact form at most 3 when
            that keeps the weight exact).
        dont_care_tolerance : float
            A bound within this of the range's end is left open; a condition open on both
            sides is dropped.
        category_threshold : float
            A categorical weight at or above this reads as 1.
        zero_below : float
            A weight below this reads as 0.
        widen_bounds : bool
            Round bounds outwards instead of to the nearest.
        states, action_masks : sequence of array_like, optional
            Observations (and their masks; every action feasible when ``None``) on which the
            rules are ranked by how often their node gives the greedy decision.
        prune : bool
            With ``states``: drop the rules that never decided.
        merge : bool
            With ``states``: merge rules with the same move, REWARDs within
            ``merge_reward_tolerance``, whose boxes overlap or touch.
        merge_reward_tolerance : float
            See ``merge``.
        top : int, optional
            Keep the first ``top`` rules.
        schema : Schema, optional
            Names the attributes (the minefield's when ``None``).

        Returns
        -------
        str or list of dict
            The rules.
        """
    def rule_fidelity(
        self,
        rules: RuleSource,
        states: Sequence[ArrayLike],
        action_masks: Optional[Sequence[ArrayLike]] = None,
        *,
        schema: Optional["Schema"] = None,
    ) -> Dict[str, Any]:
        """How faithfully ``rules`` reproduce this agent's greedy decisions on ``states``.

        The rules are inserted into a fresh agent with this agent's parameters (the later of
        two contradicting rules wins), and its greedy action is compared with this agent's.

        Returns
        -------
        dict
            ``{"states", "agreed", "agreement", "undecided", "network_undecided", "rules":
            [{"label", "decided", "agreed"}, ...]}``.
        """
    @overload
    def refinement_report(self, as_text: Literal[False] = False) -> List[Dict[str, Any]]: ...
    @overload
    def refinement_report(self, as_text: Literal[True]) -> str: ...
    def refinement_report(self, as_text: bool = False) -> Union[List[Dict[str, Any]], str]:
        """What learning did to every inserted rule (concepts §3.6).

        Returns
        -------
        list of dict or str
            One ``{"rule", "file", "line", "node", "reward", "q", "selections",
            "action_changed", "verdict", "exceptions"}`` per rule (verdict: kept,
            strengthened, weakened, overruled, superseded; exceptions: the learned nodes
            inside the rule's box that choose another action), or the text table with
            ``as_text=True``.
        """
    def weights(self, node: int, channel: Channel) -> npt.NDArray[np.float32]:
        """A node's weights on a channel (an index or ``"state"``, ``"action"``,
        ``"reward"``)."""
    def weights_array(self, channel: Channel) -> npt.NDArray[np.float32]:
        """Every node's weights on a channel, shape ``(nodes, width)``."""
    def node_q(self, node: int) -> float:
        """The Q value of a node (the agent's Q read-out, concepts §2.1)."""
    def provenance(self, node: int) -> Tuple[Literal["rule", "learned"], List[Tuple[str, str, int]], Optional[int]]:
        """Where a node came from (concepts §7.1).

        Returns
        -------
        (origin, rules, since_trial)
            ``origin`` is ``"rule"`` or ``"learned"``; ``rules`` the ``(label, file, line)``
            of every rule the node holds; ``since_trial`` the trials finished when it was
            created (``None`` when not recorded).
        """
    def save(self, path: StrPath, metadata: Optional[Dict[str, str]] = None) -> None:
        """Save the agent in the ``tdfalcon`` command's agent file format, atomically.

        JSON for a ``.json`` path, the checksummed binary form otherwise. ``metadata``
        (str to str) is added to the agent's own.
        """
    @staticmethod
    def load(path: StrPath) -> "TDFalcon":
        """Load an agent file written by ``save`` or by the ``tdfalcon`` command (either
        form).

        Raises
        ------
        OSError
            When the file cannot be read.
        AgentFileError
            When its content is wrong.
        """
    def to_bytes(self, json: bool = False) -> bytes:
        """The agent file's bytes (binary form, or JSON with ``json=True``)."""
    @staticmethod
    def from_bytes(data: bytes) -> "TDFalcon":
        """An agent from ``to_bytes``' bytes (either form, checked as ``load`` checks a
        file)."""
    def copy(self) -> "TDFalcon":
        """A copy of the agent, its random generator and open episode included: both go on
        identically."""

class Minefield:
    """The minefield navigation task (concepts §4), the native layer.

    A ``width × height`` field with ``mines`` mines, a target and a vehicle with five
    sonars; five moves; a trial ends on the target (reward 1), on a mine (0), or after
    ``max_steps`` steps (a time-out, truncated). ``step`` refuses an infeasible action with a
    ``ValueError``; ``tdfalcon.MinefieldEnv`` is the Gymnasium interface.

    Parameters
    ----------
    width, height : int
        The field's size in cells.
    mines : int
        The number of mines.
    max_steps : int
        The step limit of a trial.
    reward : str
        ``"delayed"`` (the paper's) or ``"immediate"`` (``1 / (1 + d)`` on every other step).
    """

    def __init__(
        self,
        width: int = 16,
        height: int = 16,
        mines: int = 10,
        max_steps: int = 30,
        reward: Literal["delayed", "immediate"] = "delayed",
    ) -> None: ...
    def reset(self, seed: int) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int8], Dict[str, Any]]:
        """Start a trial on the field drawn from ``seed`` (the same field as the Rust library
        and the ``tdfalcon`` command draw). Returns ``(observation, mask, info)``."""
    def reset_layout(self, layout: str) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int8], Dict[str, Any]]:
        """Start a trial from a hand-drawn field (the text rendering's glyphs). The field's
        size and mine count replace the configuration's for later resets. Returns
        ``(observation, mask, info)``."""
    def step(
        self, action: int
    ) -> Tuple[npt.NDArray[np.float32], float, bool, bool, npt.NDArray[np.int8], Dict[str, Any]]:
        """Take a move. Returns ``(observation, reward, terminated, truncated, mask, info)``."""
    def observation(self) -> npt.NDArray[np.float32]:
        """The current observation (18 float32 values)."""
    def action_mask(self) -> npt.NDArray[np.int8]:
        """The feasibility of each move from the current cell and heading (int8, 1 =
        feasible)."""
    def info(self) -> Dict[str, Any]:
        """The current trial's information: outcome, steps, start_distance, turned_around."""
    @property
    def running(self) -> bool:
        """Whether a trial is running (``step`` may be called)."""
    @property
    def steps(self) -> int:
        """Steps taken in the current trial."""
    @property
    def config(self) -> Dict[str, Any]:
        """The configuration: width, height, mines, max_steps, reward."""
    @property
    def vehicle(self) -> Tuple[int, int]:
        """The vehicle's cell ``(x, y)`` (x the column, y the row from the top)."""
    @property
    def target(self) -> Tuple[int, int]:
        """The target's cell ``(x, y)``."""
    @property
    def mines(self) -> List[Tuple[int, int]]:
        """The mines' cells ``[(x, y), ...]``."""
    @property
    def heading(self) -> str:
        """The vehicle's heading (``North``, ``NorthEast``, ...)."""
    def render(self) -> str:
        """The text rendering of the field."""

StateAttribute = Tuple[str, Union[None, Tuple[float, float], Sequence[str]]]

class Schema:
    """The attributes of a task, which rules are written against (concepts §3.1).

    Parameters
    ----------
    state : sequence of (name, declaration)
        ``(name, (low, high))`` for a number in ``[low, high]`` (rules and observations are
        written in those units; the state vector holds ``(v − low) / (high − low)`` and its
        complement), ``(name, None)`` for a number already in [0, 1], or ``(name, [value,
        ...])`` for a categorical attribute (one-hot). Names are letters, digits and ``_``,
        starting with a letter.
    actions : sequence of str
        The values of the one categorical action attribute, in action-index order.
    action_name : str
        The action attribute's name.

    Raises
    ------
    ValueError
        For a bad declaration, naming the attribute.

    Examples
    --------
    >>> schema = tdfalcon.Schema(
    ...     state=[("PoleAngle", (-0.21, 0.21)), ("Light", ["Red", "Green"]), ("Level", None)],
    ...     actions=["Left", "Right"], action_name="Push")
    """

    def __init__(self, state: Sequence[StateAttribute], actions: Sequence[str], *, action_name: str = "Action") -> None: ...
    @property
    def state_width(self) -> int:
        """Width of the state vector (two per numeric attribute, one per categorical value)."""
    @property
    def action_count(self) -> int:
        """Number of actions."""
    @property
    def action_name(self) -> str:
        """The action attribute's name."""
    @property
    def actions(self) -> List[str]:
        """The action names, in action-index order."""
    @property
    def names(self) -> List[str]:
        """The state attribute names, in order."""
    @property
    def state_attributes(self) -> List[Dict[str, Any]]:
        """The state attributes in order: ``{"name", "kind", "offset", "width", "bounds" |
        "values"}`` (bounds ``(0.0, 1.0)`` for a numeric attribute declared without)."""
    def encode(self, values: Sequence[Union[float, int, str]]) -> npt.NDArray[np.float32]:
        """Encode one value per state attribute (a number for a numeric one, a value name or
        index for a categorical one) into the complement-coded state vector (float32).

        Raises
        ------
        ValueError
            For a value outside its attribute's bounds (``FalconObservation`` clips first).
        """
    def parse_rules(
        self, rules: RuleSource, *, name: Optional[str] = None, not_equal_margin: float = 1.0
    ) -> List[Dict[str, Any]]:
        """Parse and check rules against the schema, and translate them (concepts §3.3).

        Parameters
        ----------
        rules : str or os.PathLike
            Rule text, or a path (an ``os.PathLike`` or a string naming a file).
        name : str, optional
            Names the text in messages.
        not_equal_margin : float
            As in ``TDFalcon.insert_rules``.

        Returns
        -------
        list of dict
            One ``{"label", "file", "line", "text", "state", "action", "reward"}`` per rule,
            the last three the translated channel vectors.

        Raises
        ------
        RulesError
            Every problem of the text at once, with line, column and caret.
        FileNotFoundError
            For a path that does not exist.
        """
    def check_rules(self, rules: RuleSource, *, name: Optional[str] = None) -> int:
        """Check rules against the schema without translating them: the number of rules, or
        a ``RulesError`` listing every problem (as ``parse_rules``)."""
    def to_json(self) -> str:
        """The schema as JSON (read back by ``Schema.from_json``)."""
    @staticmethod
    def from_json(text: str) -> "Schema":
        """A schema from ``to_json``'s text (checked again)."""


class NativeEncoder:
    """A ``SpaceEncoder``'s encoding in Rust (``SpaceEncoder(space).native``): the same
    float32 bytes, the same clipping count and the same errors, without a numpy call for
    contiguous float32 / float64 / int64 arrays and Python ints. The training loops hand it the
    raw observation of every step. Pickles and copies."""

    def __init__(self, spec: List[Tuple[str, Tuple[Any, ...], int, List[str], Any]]) -> None:
        """Made from the parts of a ``SpaceEncoder``: ``(kind, path, offset, names, extra)``,
        ``kind`` ``"box"`` (``extra`` = ``(low, high)``), ``"categorical"`` (``(sizes,
        starts)``) or ``"binary"`` (``None``)."""
    @property
    def width(self) -> int:
        """Width of the state vector."""
    def encode(self, obs: Any) -> Tuple[npt.NDArray[np.float32], int]:
        """``(state, clipped)`` of one observation: the state vector and how many ``Box``
        values were clipped to their bounds. ``ValueError`` / ``TypeError`` naming the part
        or attribute for an observation outside the space."""
    def encode_batch(self, obs: Any, n: int) -> Tuple[npt.NDArray[np.float32], List[int]]:
        """``(states, clipped)`` of a vector environment's batch of ``n`` observations (every
        part with the copies on its first axis): a ``(n, width)`` array, a count per copy;
        errors name the copy."""


class VectorLoop:
    """The per-step loop ``tdfalcon.train`` and ``evaluate`` run on a Gymnasium vector
    environment of ``n`` copies (autoreset in the next-step mode): one open episode per copy,
    one agent. ``begin`` after ``envs.reset``, then ``step`` after every
    ``envs.step(loop.actions)``; every copy is read and checked before any learns."""

    def __init__(self, n: int, encoder: NativeEncoder, scaling: Any, action_start: int = 0,
                 max_episode_steps: Optional[int] = None) -> None:
        """``scaling``: ``("unit",)``, ``("minmax", low, high)``, ``("discounted", low, high,
        discount)`` or a callable ``(reward, terminated) -> float``."""
    @property
    def actions(self) -> npt.NDArray[np.int64]:
        """The actions of the next ``envs.step`` (the same array every call)."""
    def begin(self, agent: TDFalcon, obs: Any, infos: Dict[str, Any]) -> None:
        """Begin every copy's episode in the observations of ``envs.reset``."""
    def step(self, agent: TDFalcon, obs: Any, rewards: Any, terminations: Any, truncations: Any,
             infos: Dict[str, Any], steps_left: Optional[int] = None,
             stop_after: Optional[int] = None) -> Tuple[List[int], int]:
        """Learn every copy's transition, copy 0 first, and choose its next action; a copy
        whose episode ends ends a trial. Returns ``(ended copies, transitions learned)``."""
    def episode(self, i: int) -> Tuple[float, int, bool, bool, int]:
        """``(return, length, terminated, truncated, clipped)`` of copy ``i``'s episode."""
    def greedy(self, agent: TDFalcon, obs: Any, infos: Dict[str, Any]) -> List[int]:
        """Greedy actions of every copy into ``actions``; the copies where no node answered."""
