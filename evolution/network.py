"""Genomes of connection descriptors and the networks they build (paper, Tables 1-2).

A genome is a bit string of ``n_descriptors x 20`` bits. One descriptor:

=========  ======  =====================================================
field      bits    meaning
=========  ======  =====================================================
from       7       source node, big-endian
to         7       destination node, big-endian
weight     6       first bit the sign (1 = negative), then 5 bits magnitude
=========  ======  =====================================================

Nodes: inputs 0..31, hidden 32..52, outputs 53..57, and with ``bias=True`` node
58, a constant 1. ``mapping="ignore"`` drops descriptors that name no node or do
not feed forward; ``"modulo"`` first maps the fields onto valid sources
(``from % 53``, or 54 with the bias) and targets (``32 + to % 26``). Then
``matrix[from][to] += weight * weight_scale`` for every active descriptor.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from evolution import decision as D
from evolution import decoding
from evolution import layout as K
from pursuit_common import options
from pursuit_common.options import option

ACTIVATIONS = {"identity": K.ACT_IDENTITY, "tanh": K.ACT_TANH, "relu": K.ACT_RELU,
               "step": K.ACT_STEP}
MAPPINGS = {"ignore": K.MAP_IGNORE, "modulo": K.MAP_MODULO}
TIES = ("lowest", "random")


@dataclass(frozen=True)
class NetworkSpec:
    """How a genome becomes a controller.

    Attributes:
        n_descriptors: connection descriptors per genome (genome = 20x bits).
        mapping: ``"ignore"`` or ``"modulo"`` (see module docstring).
        activation: hidden-node activation, one of :data:`ACTIVATIONS`.
            Outputs are linear; the action is their argmax.
        weight_scale: a weight field of magnitude m means ``m * weight_scale``.
        ties: ``"lowest"`` (the lowest-numbered output wins a tie, so a blind
            net EATs) or ``"random"`` (uniform among tied outputs).
        bias: add node 58, a constant-1 input.
    """

    # Defaults from the study (docs/study.md): modulo mapping, random ties and
    # the bias input learned fastest and keep a blind robot able to wander. The
    # paper's literal reading (docs/rules.md): descriptors that name no node
    # ignored, lowest-index ties, no bias input.
    n_descriptors: int = option(100, flag="--descriptors", bound=(2, 100_000),
                                help="n_descriptors")
    mapping: str = option("modulo", choices=tuple(MAPPINGS), paper="ignore")
    activation: str = option("tanh", choices=tuple(ACTIVATIONS))
    weight_scale: float = option(0.125)
    ties: str = option("random", choices=TIES, paper="lowest")
    bias: bool = option(True, toggle=True, help="constant-1 input node 58", paper=False)

    def __post_init__(self) -> None:
        options.check(self)
        ws = self.weight_scale
        if isinstance(ws, bool) or not isinstance(ws, int | float) or not 0 < ws < 1e6:
            raise ValueError(f"weight_scale must be a positive number, got {ws!r}")
        if not isinstance(self.bias, bool):
            raise ValueError(f"bias must be True or False, got {self.bias!r}")

    @property
    def genome_bits(self) -> int:
        """Length of a genome in bits."""
        return self.n_descriptors * K.DESCRIPTOR_BITS

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return asdict(self)


def random_genomes(spec: NetworkSpec, shape: tuple[int, ...], rng: np.random.Generator
                   ) -> np.ndarray:
    """Uniformly random genomes, array ``shape + (genome_bits,)`` of 0/1 uint8."""
    return rng.integers(0, 2, size=(*shape, spec.genome_bits), dtype=np.uint8)


def encode_descriptor(src: int, dst: int, weight: int) -> np.ndarray:
    """The 20 bits of one descriptor; ``weight`` is an integer in -31..31."""
    if not (0 <= src < 128 and 0 <= dst < 128 and -31 <= weight <= 31):
        raise ValueError("descriptor fields: src, dst in 0..127, weight in -31..31")
    bits = [int(b) for b in f"{src:07b}{dst:07b}{int(weight < 0)}{abs(weight):05b}"]
    return np.array(bits, dtype=np.uint8)


def encode_genome(descriptors: list[tuple[int, int, int]], n_descriptors: int | None = None,
                  filler: tuple[int, int, int] = (127, 127, 0)) -> np.ndarray:
    """A genome from ``(src, dst, weight)`` triples, padded with inactive ``filler``."""
    n = n_descriptors or len(descriptors)
    if len(descriptors) > n:
        raise ValueError(f"{len(descriptors)} descriptors do not fit in {n}")
    rows = list(descriptors) + [filler] * (n - len(descriptors))
    return np.concatenate([encode_descriptor(*d) for d in rows])


@dataclass
class Networks:
    """Decoded networks of many genomes as one sparse edge list.

    Edges of network ``g`` are ``ptr[g]:ptr[g+1]`` of ``src``, ``dst``, ``w``,
    in source order; those leaving node ``f`` are ``soff[g, f]:soff[g, f+1]``.
    """

    ptr: np.ndarray
    soff: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    w: np.ndarray

    def __len__(self) -> int:
        return len(self.ptr) - 1

    def kernel_view(self) -> D.Nets:
        """The arrays the compiled decision reads (:class:`evolution.decision.Nets`)."""
        return D.Nets(self.soff, self.dst, self.w)

    def matrix(self, g: int, n_nodes: int = K.N_NODES) -> np.ndarray:
        """Dense (59, 59) weight matrix ``m[from, to]`` of network ``g``."""
        m = np.zeros((n_nodes, n_nodes))
        sl = slice(self.ptr[g], self.ptr[g + 1])
        np.add.at(m, (self.src[sl], self.dst[sl]), self.w[sl])
        return m


def brain(spec: NetworkSpec) -> D.Brain:
    """The compiled decision rule of ``spec``: activation code and tie rule."""
    return D.Brain(ACTIVATIONS[spec.activation], spec.ties == "random")


def decode_spec(spec: NetworkSpec, fold_copy: bool = False) -> decoding.DecodeSpec:
    """The compiled decoding's :class:`~evolution.decoding.DecodeSpec` of ``spec``."""
    return decoding.DecodeSpec(int(spec.n_descriptors), int(MAPPINGS[spec.mapping]),
                               bool(spec.bias), bool(fold_copy), float(spec.weight_scale))


def decode(genomes: np.ndarray, spec: NetworkSpec, fold_copy: bool = False,
           prune: bool = False) -> Networks:
    """Decode genomes (..., L) into :class:`Networks` (flattened over leading axes).

    ``fold_copy`` moves edges from inputs 16..31 onto 0..15; exact when the
    inputs are the paper's duplicated 16 bits (``observation="paper32"``).
    ``prune`` drops hidden nodes with no path to an output; the outputs, and
    so the actions, are unchanged (for playing; keep it off to read the matrix).
    """
    g = np.ascontiguousarray(genomes, dtype=np.uint8).reshape(-1, genomes.shape[-1])
    if g.shape[1] != spec.genome_bits:
        raise ValueError(f"genomes have {g.shape[1]} bits, spec needs {spec.genome_bits}")
    rules = decode_spec(spec, fold_copy)
    ptr, soff, src, dst, w = decoding.decode_population(g, rules, prune)
    return Networks(ptr, soff, src, dst, w)


def forward_reference(matrix: np.ndarray, inputs: np.ndarray, activation: str, bias: bool
                      ) -> np.ndarray:
    """Plain-numpy forward pass over a dense matrix; returns the 5 output sums.

    The independent reference the compiled pass is tested against.
    """
    act = {"identity": lambda x: x, "tanh": np.tanh, "relu": lambda x: max(x, 0.0),
           "step": lambda x: 1.0 if x > 0 else 0.0}[activation]
    v = np.zeros(K.N_NODES)
    v[: K.N_INPUT] = inputs
    v[K.BIAS] = 1.0 if bias else 0.0
    for node in range(K.HIDDEN0, K.OUTPUT0):
        v[node] = act(float(v @ matrix[:, node]))
    return np.array([float(v @ matrix[:, o]) for o in range(K.OUTPUT0, K.BIAS)])
