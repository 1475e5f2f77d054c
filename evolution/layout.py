"""The genome's bit layout and the networks' node numbering (``docs/rules.md``).

Node numbering: inputs 0..31, hidden 32..52, outputs 53..57, and an optional bias
node 58 that always outputs 1. A genome is a row of 20-bit descriptors, each
``from`` (7 bits), ``to`` (7 bits), a sign bit and a 5-bit weight magnitude.
These names are shared by the compiled decoding (:mod:`evolution.decoding`), the
decision (:mod:`evolution.decision`), the operators
(:mod:`evolution.selection.operators`) and the readers of a network.
"""

from __future__ import annotations

N_INPUT = 32
HIDDEN0 = 32
N_HIDDEN = 21
OUTPUT0 = 53
N_OUTPUT = 5
BIAS = 58
N_NODES = 59  # including the bias node
DESCRIPTOR_BITS = 20
FIELD_BITS = 7
WEIGHT_BITS = 6

#: Hidden activation codes (``evolution.network.ACTIVATIONS``).
ACT_IDENTITY, ACT_TANH, ACT_RELU, ACT_STEP = 0, 1, 2, 3
#: Codes of the out-of-range node rules (``evolution.network.MAPPINGS``).
MAP_IGNORE, MAP_MODULO = 0, 1
#: Batches smaller than this run on the calling thread: starting the thread team
#: costs more than it saves, and far more when the CPUs are busy.
PARALLEL_MIN = 64
