"""The report renders the one per-flight analysis: analyse() computes the loop tracking, noise
spectra, controller settings and what-if flights once, and no section computes them again."""

from __future__ import annotations

import pytest

from logtool import open_log
from logtool.airframe import load_airframe
from logtool.analysis import analyse
from logtool.sim import SimConfig, save_flight, simulate
from reports import build_report
from tests.conftest import REPO

FX450 = REPO / 'fixtures' / 'airframes' / 'fx450.toml'


def _refuse(*_args: object, **_kwargs: object) -> None:
    msg = 'a section recomputed what the analysis holds'
    raise AssertionError(msg)


def test_sections_only_render_the_analysis(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    flight = simulate(load_airframe(FX450), SimConfig(manoeuvre='identification', duration=30.0,
                                                      seed=3))
    path, _ = save_flight(flight, tmp_path / 'flight.ulg', groundtruth=False)
    log = open_log(path)
    stages: list[str] = []
    analysis = analyse(log, airframe=FX450, identify=False, progress=stages.append)
    assert analysis.loops is not None and 'rate' in analysis.loops.loops
    assert analysis.spectra is not None and analysis.spectra.gyro_spectrum is not None
    assert analysis.controller is not None and analysis.controller.plan.model is not None
    assert analysis.replay is not None and analysis.replay.what_if is not None
    assert {'Tracking', 'Noise spectra', 'Controller', 'Replay'} <= set(stages)
    for name in ('reports.sections.tracking.tracking_loops',
                 'reports.sections.noise.noise_spectra',
                 'reports.sections.controller.controller_settings',
                 'reports.sections.replay.run_replays',
                 'logtool.analysis.model_control.controller_settings',
                 'logtool.tuning.plan.tuning_plan',
                 'logtool.replay.what_if'):
        monkeypatch.setattr(name, _refuse)
    report = build_report(log, analysis=analysis)
    sections = {s.key: s for s in report.sections}
    assert sections['tracking'].data['rate']
    assert sections['noise'].data[analysis.spectra.gyro]['peaks'] == \
        analysis.spectra.gyro_spectrum.peaks
    assert sections['controller'].data['seed_controllers'] == analysis.controller.seeds
    assert 'what_if' in sections['replay'].data
    # the controller section shows the plan analyse() made with the gyro peaks (as `tune`)
    assert sections['controller'].data['tuning'] is not None
