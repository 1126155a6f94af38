"""``uavoran completion bash``: a shell completion script that completes scenario names."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from services.cli import main


def test_bash_completion_completes_scenario_names(tmp_path, capsys) -> None:
    assert main(["completion", "bash"]) == 0
    script = tmp_path / "uavoran.bash"
    script.write_text(capsys.readouterr().out)
    bash = shutil.which("bash")
    if bash is None:
        pytest.skip("no bash here")
    line = "uavoran train --scenario mu"
    probe = f"""
source {script}
COMP_WORDS=(uavoran train --scenario mu); COMP_CWORD=3
COMP_LINE="{line}"; COMP_POINT=${{#COMP_LINE}}
_shtab_uavoran uavoran mu --scenario
echo "${{COMPREPLY[@]}}"
"""
    out = subprocess.run([bash, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["munich"]
