"""``python -m services.grasp``: the grasp planning service process."""

from __future__ import annotations

import sys

from common.service_main import run_service
from services.grasp.config import GraspConfig
from services.grasp.service import register

if __name__ == "__main__":
    sys.exit(run_service("grasp", register, GraspConfig))
