"""Every params file parses into the typed configs (an unknown or misspelt key fails here)."""

from pathlib import Path

import pytest

from pdc.config import from_dict, load_params
from pdc.data.mini import MiniDataConfig
from pdc.data.pregrasp_build import ExtractPregraspsConfig
from pdc.data.retarget import RetargetConfig
from pdc.scenes.config import SynthKitchensConfig
from pdc.train.imitator import TrainImitatorConfig
from pdc.train.kitchen import TrainKitchenConfig
from pdc.train.oracle import TrainOracleConfig
from pdc.train.prior import DistillPriorConfig
from pdc.train.tabletop import TrainTabletopConfig

REPO = Path(__file__).resolve().parents[1]
SECTIONS = {"mini_data": MiniDataConfig, "retarget": RetargetConfig,
            "train_imitator": TrainImitatorConfig, "distill_prior": DistillPriorConfig,
            "extract_pregrasps": ExtractPregraspsConfig, "synth_kitchens": SynthKitchensConfig,
            "train_oracle": TrainOracleConfig, "train_tabletop": TrainTabletopConfig,
            "train_kitchen": TrainKitchenConfig}


@pytest.mark.parametrize("name", ["params.yaml", "params-paper.yaml"])
def test_params_files_parse(name):
    params = load_params(REPO / name)
    for section, cls in SECTIONS.items():
        from_dict(cls, params[section], f"{name}:{section}")
    assert set(params["data"]) == {"amass", "grab"}


def test_unknown_key_is_refused():
    with pytest.raises(ValueError, match="unknown key.*lrr"):
        from_dict(TrainImitatorConfig, {"ppo": {"lrr": 1.0}}, "x")


def test_params_yaml_is_in_the_layout_dvc_writes_back():
    """``dvc exp run -S train_oracle.ppo.action_sigma=0.7`` changes that one line of
    params.yaml, comments kept: the file is what DVC's round trip (ruamel.yaml) writes back.
    Breaks on a flow list (``[256, 256]``), a flow map wider than 80 columns or a quoted
    ``""``; ``python -m pdc.tools.dvc_setup --params-layout`` rewrites the file so."""
    import difflib

    pytest.importorskip("dvc")
    from pdc.tools.dvc_setup import written_back
    path = REPO / "params.yaml"
    text = path.read_text()
    assert written_back(path) == text, "python -m pdc.tools.dvc_setup --params-layout"
    changed = [line for line in difflib.unified_diff(
        text.splitlines(), written_back(path, "train_oracle.ppo.action_sigma=0.7").splitlines(),
        lineterm="", n=0) if line[:1] in "+-" and line[:3] not in ("+++", "---")]
    assert len(changed) == 2 and "action_sigma: 0.7" in changed[1], changed
