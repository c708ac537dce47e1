"""choreo_runtime: the code every robot runs (Python 3.8-compatible, numpy only)."""

from .plan import PLAN_FORMAT as PLAN_FORMAT
from .plan import PLAN_VERSION as PLAN_VERSION
from .plan import SUPPORTED_VERSIONS as SUPPORTED_VERSIONS
from .plan import Event as Event
from .plan import Plan as Plan
from .plan import PlanError as PlanError
from .plan import RobotSpec as RobotSpec
from .plan import Segment as Segment
from .plan import Turn as Turn
from .plan import canonical_bytes as canonical_bytes
from .plan import load_plan as load_plan
from .plan import plan_digest as plan_digest
from .plan import seal_plan as seal_plan
from .plan import turn_duration_s as turn_duration_s
