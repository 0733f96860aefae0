"""The report's studies section, read back from a claim folder made here by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from formflight.errors import FormflightError
from formflight.report import build_report, claim_section
from formflight.studies import sweep as sw
from formflight.studies.report import collect_claim


def _claim_folder(root: Path) -> Path:
    """``tuned/runs.parquet`` with SMC-PD exactly half as slow as LQR-I in every case,
    and one tuning study of three trials."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    rows = []
    for case in ("nominal", "mismatch"):
        for seed in range(5):
            for ctrl, settle in (("lqr", 4.0 + seed), ("smc", 2.0 + seed / 2)):
                rows.append({"run_id": f"{case}{seed}{ctrl}", "case": case, "controller": ctrl,
                             "seed": seed, "params": json.dumps({}), "error": None,
                             "wall_s": 1.0, "settling_time_s": settle, "collisions": 0,
                             "crashed": 0, "rotor_energy_j": 1e4,
                             "energy_efficiency_m_per_kj": 5.0})  # fmt: skip
    (root / "tuned").mkdir(parents=True)
    sw._write(rows, root / "tuned" / sw.TABLE)
    (root / "tune-lqr").mkdir()
    store = JournalStorage(JournalFileBackend(str(root / "tune-lqr" / "study.journal")))
    study = optuna.create_study(study_name="formflight-x-lqr-tpe", storage=store)
    for k, value in enumerate((5.0, 4.0, 4.5)):
        trial = study.ask()
        trial.suggest_float("q_integral", 0.01, 100.0, log=True)
        trial.set_user_attr("violations", [0.0 if k != 2 else 1.0])
        study.tell(trial, value)
    return root


def test_the_section_shows_each_case_s_ratio_and_writes_its_pictures(tmp_path: Path) -> None:
    folder = _claim_folder(tmp_path / "claim")
    index = build_report(tmp_path / "report", sections=[claim_section(folder)])
    page = index.read_text()
    assert "Studies: the SMC/LQR claim" in page and "tuned LQR-I and SMC-PD" in page
    assert page.count("<td>0.5</td>") == 2  # the paired ratio, in both cases
    for name in ("settling.png", "tuning.png"):
        assert (tmp_path / "report" / "studies" / "sweep0" / name).is_file()
    data = collect_claim(folder)
    ((trials, _),) = data.studies.values()
    assert [t[2] for t in trials] == [True, True, False]


def test_a_folder_without_sweeps_is_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(FormflightError, match="make claim-study writes them"):
        collect_claim(tmp_path)
