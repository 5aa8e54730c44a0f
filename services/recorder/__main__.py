"""``python -m services.recorder``: record every bus message to MCAP until SIGTERM."""

import sys

from common.service_main import run_service
from services.recorder.config import RecorderConfig
from services.recorder.service import register

if __name__ == "__main__":
    sys.exit(run_service("recorder", register, RecorderConfig))
