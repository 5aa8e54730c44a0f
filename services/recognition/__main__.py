"""``python -m services.recognition``: the recognition service process."""

from __future__ import annotations

import sys

from common.service_main import run_service
from services.recognition.config import RecognitionConfig
from services.recognition.service import register

if __name__ == "__main__":
    sys.exit(run_service("recognition", register, RecognitionConfig))
