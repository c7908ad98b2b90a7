"""`pip install lerobot_policy_focal_cvae` (no `sim` extra) gives a working policy: the plugin registers,
trains and predicts without MuJoCo, gym-aloha or matplotlib; the sim commands say which extra they need."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# Modules of the `sim` and `bench` extras, made unimportable in a fresh interpreter.
BLOCK = (
    "import sys\nfor m in ('mujoco', 'gym_aloha', 'dm_control', 'matplotlib'):\n    sys.modules[m] = None\n"
)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", BLOCK + code], capture_output=True, text=True, cwd=REPO, timeout=300
    )


def test_the_policy_trains_and_predicts_without_the_sim_extra():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.policies.factory import get_policy_class\n"
        "from tests.policy.tiny import make_batch, make_config\n"
        "policy = get_policy_class('focal_cvae')(make_config())\n"
        "loss, _ = policy(make_batch(policy.config))\n"
        "loss.backward()\n"
        "policy.eval()\n"
        "print(tuple(policy.predict_action_chunk(make_batch(policy.config, with_action=False)).shape))\n"
        "assert get_policy_class('act_trainable_norm').__name__ == 'ACTTrainableNormPolicy'\n"
        "loaded = [m for m in ('mujoco', 'gym_aloha', 'dm_control', 'matplotlib') if sys.modules[m] is not None]\n"
        "assert not loaded, loaded\n"
    )
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "(2, 10, 14)" in proc.stdout


def test_the_sim_commands_name_the_extra_they_need():
    proc = _run(
        "from lerobot_focal.cli.record_sim import main\n"
        "main(['--task', 'transfer_cube', '--root', '/nonexistent/never_written'])\n"
    )
    assert proc.returncode == 2
    assert "lerobot-focal-record-sim: error: " in proc.stderr
    assert "pip install 'lerobot_policy_focal_cvae[sim]'" in proc.stderr and "mujoco" in proc.stderr
