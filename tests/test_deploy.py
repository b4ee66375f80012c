"""The deployment settings a class's server relies on (issue 24, item 6; docs/deploy.md)."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_config_pins_what_a_served_app_needs():
    from biomotion_app import _upload

    config = tomllib.loads((ROOT / ".streamlit" / "config.toml").read_text())
    server = config["server"]
    assert server["headless"] is True and server["enableXsrfProtection"] is True
    assert server["enableCORS"] is True  # False would mean no cross-origin protection at all
    assert server["fileWatcherType"] == "none" and server["address"] == "127.0.0.1"
    assert server["maxUploadSize"] * 2**20 == _upload.MAX_UPLOAD_BYTES == 50 * 2**20
    assert config["client"]["showErrorDetails"] == "none"
    doc = (ROOT / "docs" / "deploy.md").read_text()
    for key in ("address", "headless", "maxUploadSize", "enableXsrfProtection", "enableCORS",
                "fileWatcherType"):
        assert f"`server.{key}`" in doc, key
    for topic in ("TLS", "BIOMOTION_UPLOADS", "BIOMOTION_CACHE", "traceback", "Authentication",
                  "Rate limits", "Sticky sessions"):
        assert topic in doc, topic
