"""Saved SB3 models: a crafted zip's pickled entries never run."""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile

import pytest

pytest.importorskip("stable_baselines3")

from baselines import sb3_agents  # noqa: E402
from baselines.model_files import serialized_keys  # noqa: E402
from pursuit.cli import main as pursuit  # noqa: E402
from pursuit_env.config import PursuitConfig  # noqa: E402

pytestmark = pytest.mark.rl
SMALL = PursuitConfig(grid_size=7, n_predators=5)


class WritesAFile:
    """Unpickling this writes ``path``: what a hostile model file would do."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (exec, (f"open({self.path!r}, 'w').write('pwned')",))


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    sb3_agents.train("ppo", 100, out=out, config=SMALL, progress=False, tensorboard=False,
                     n_worlds=1, n_steps=20, batch_size=20, n_epochs=1, net_arch=[8])
    return out


def _rewrite(src, dst, replace):
    """Copy zip ``src`` to ``dst`` with entries replaced by ``replace[name]`` bytes."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, replace.get(item.filename, zin.read(item.filename)))


def _crafted_data(src, marker):
    with zipfile.ZipFile(src) as z:
        data = json.loads(z.read("data"))
    evil = base64.b64encode(pickle.dumps(WritesAFile(marker))).decode()
    for value in data.values():  # every pickled entry becomes the payload
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = evil
    data["extra_payload"] = {":type:": "x", ":serialized:": evil}
    return json.dumps(data).encode()


def test_pickled_entries_are_listed(model_dir):
    keys = serialized_keys(model_dir / "model.zip")
    assert "observation_space" in keys and "policy_class" in keys


def test_crafted_data_entry_is_never_unpickled(model_dir, tmp_path):
    marker = tmp_path / "pwned.txt"
    bad = tmp_path / "model.zip"
    _rewrite(model_dir / "model.zip", bad, {"data": _crafted_data(model_dir / "model.zip", marker)})
    # with the sidecar: the known pickled entries are rebuilt, an unknown one is refused
    (tmp_path / "model.json").write_text((model_dir / "model.json").read_text())
    with pytest.raises(ValueError, match="extra_payload"):
        sb3_agents.load_policy(str(bad), SMALL)
    assert not marker.exists()
    # without the sidecar: refused before the zip is opened by SB3
    (tmp_path / "model.json").unlink()
    with pytest.raises(ValueError, match="trust-model"):
        sb3_agents.load_policy(str(bad), SMALL)
    assert not marker.exists()
    assert pursuit(["eval", str(bad), "--grid-size", "7", "--n-predators", "5",
                    "--episodes", "2"]) == 2
    assert pursuit(["compare", "--teams", f"x={bad}", "--episodes", "2", "--out",
                    str(tmp_path / "cmp"), "--grid-size", "7", "--n-predators", "5"]) == 2
    assert not marker.exists() and not (tmp_path / "cmp" / "compare.md").exists()
    # the danger is real: SB3's own loader (what --trust-model asks for) runs it
    with pytest.raises(Exception):  # noqa: B017 - whatever SB3 makes of the payload
        sb3_agents.load_model(bad, trust=True)
    assert marker.read_text() == "pwned"


def test_only_the_payload_keys_replaced_still_safe(model_dir, tmp_path):
    """The sidecar path replaces every pickled key SB3 writes: the crafted values never run."""
    marker = tmp_path / "pwned.txt"
    src = model_dir / "model.zip"
    with zipfile.ZipFile(src) as z:
        data = json.loads(z.read("data"))
    evil = base64.b64encode(pickle.dumps(WritesAFile(marker))).decode()
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = evil
    bad = tmp_path / "model.zip"
    _rewrite(src, bad, {"data": json.dumps(data).encode()})
    (tmp_path / "model.json").write_text((model_dir / "model.json").read_text())
    policy = sb3_agents.load_policy(str(bad), SMALL)  # loads: spaces and policy from the sidecar
    assert not marker.exists()
    from pursuit_env.evaluate import run_episodes

    a = run_episodes(policy, SMALL, 4, seed=1)
    b = run_episodes(sb3_agents.load_policy(str(model_dir), SMALL), SMALL, 4, seed=1)
    assert (a["team_reward"] == b["team_reward"]).all()  # the same weights, the same play


def test_crafted_weights_file_is_refused(model_dir, tmp_path):
    marker = tmp_path / "pwned.txt"
    buf = io.BytesIO()
    pickle.dump(WritesAFile(marker), buf)
    bad = tmp_path / "model.zip"
    _rewrite(model_dir / "model.zip", bad, {"policy.pth": buf.getvalue()})
    (tmp_path / "model.json").write_text((model_dir / "model.json").read_text())
    with pytest.raises(ValueError):
        sb3_agents.load_policy(str(bad), SMALL)
    assert not marker.exists()


def test_damaged_zip_and_sidecar_are_one_line_errors(model_dir, tmp_path):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"PK\x03\x04 not really")
    (tmp_path / "model.json").write_text((model_dir / "model.json").read_text())
    with pytest.raises(ValueError):
        sb3_agents.load_policy(str(bad), SMALL)
    (tmp_path / "model.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        sb3_agents.load_policy(str(bad), SMALL)
