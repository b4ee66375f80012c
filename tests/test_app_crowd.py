"""The app's sampled individuals: the Generator page's individual and crowd, the quiz's runner."""

import io
import zipfile

import numpy as np
import pandas as pd
import pytest

from test_app import app, no_problem, record_downloads  # noqa: F401 (the fixture)

pytestmark = pytest.mark.slow


def test_generator_page_shows_an_individual_and_a_crowd():
    from biomotion_app import _shared as sh

    at = app("generator")
    at.radio(key="gen_who").set_value("individual").run()
    no_problem(at)
    at.number_input(key="gen_style_seed").set_value(12).run()
    no_problem(at)
    at.button(key="gen_new_runner").click().run()
    seed = at.session_state["gen_style_seed"]
    assert seed != 12
    at.toggle(key="gen_crowd_on").set_value(True).run()
    at.slider(key="gen_crowd_n").set_value(3).run()
    no_problem(at)
    assert any("3 sampled individuals" in c.value and f"seed {seed}" in c.value
               for c in at.caption)
    with zipfile.ZipFile(io.BytesIO(download_bytes("crowd.zip"))) as archive:
        names = sorted(archive.namelist())
        table = pd.read_csv(archive.open("crowd.csv"))
    assert names == ["crowd.csv", "runner_001.bvh", "runner_002.bvh", "runner_003.bvh"]
    assert list(table["individual"]) == [0, 1, 2] and (table["seed"] == seed).all()
    # the crowd is the shared generator's sample for the page's inputs
    gen = sh.generator("simulated-lab", sh.N_SAMPLES, sh.DEFAULT_PRESET, 50, 0)
    inputs = {k: at.slider(key=f"gen_{k}").value for k in ("age", "height_m", "weight_kg",
                                                            "speed_m_s")}
    expected = gen.sample({**inputs, "sex": at.radio(key="gen_sex").value}, n=3, seed=seed)
    assert np.allclose(table["stride_duration_s"], [c.stride_duration_s for c in expected])
    at.radio(key="gen_who").set_value("average").run()  # back to the average: still fine
    no_problem(at)


def download_bytes(name: str) -> bytes:
    from test_app import RecordingFiles

    data = RecordingFiles.deferred[name]()
    return data if isinstance(data, bytes) else data.encode()


def test_quiz_shows_a_sampled_individual_from_the_fold_without_the_runner():
    from biomotion_app import _shared as sh

    at = app("quiz")
    no_problem(at)
    res = sh.validation("simulated-lab", sh.N_SAMPLES, "loso", sh.DEFAULT_PRESET, 50, 0)
    obs = sh.observations("simulated-lab", sh.N_SAMPLES)[0]
    samples = res.samples["generator"]
    assert samples.shape == obs.W.shape
    i = at.session_state["quiz_round"]["observation"]
    # an individual, not the average runner, and not the measured stride
    assert np.abs(samples[i] - res.predictions["generator"][i]).max() > 1.0
    assert np.abs(samples[i] - obs.W[i]).max() > 1.0
