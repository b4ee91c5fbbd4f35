"""CI only (.ci/clients.sh): the Python client generated from openapi/openapi.json by
openapi-python-client, called against the release server at $BASE. Each step checks the
answer's parsed model, not only the status."""

import os
import sys

from quayplan_client import Client
from quayplan_client.api.plans import create_plan, get_plan, plan_events, plan_export, plan_plot
from quayplan_client.api.scenes import quay_crane_scene
from quayplan_client.models import (
    Accepted,
    ParamsInput,
    PlanExportName,
    PlanJob,
    PlanRequest,
    Problem,
    QuayCraneParams,
    Scene,
)
from quayplan_client.types import File


def check(ok: bool, what: str) -> None:
    if not ok:
        sys.exit(f"python client: FAILED: {what}")
    print(f"ok - {what}")


client = Client(base_url=os.environ["BASE"], timeout=90.0, raise_on_unexpected_status=True)

# A plan, held with ?wait until it is final.
r = create_plan.sync_detailed(
    client=client, body=PlanRequest(scene="default", params=ParamsInput(seed=7))
)
check(r.status_code == 202 and isinstance(r.parsed, Accepted), "POST /v1/plans answers 202")
job_id = r.parsed.id
r = get_plan.sync_detailed(client=client, id=job_id, wait=60)
check(
    isinstance(r.parsed, PlanJob) and r.parsed.status.value == "succeeded",
    "GET /v1/plans/{id}?wait=60 holds until the job succeeded",
)
segments = len(r.parsed.result.trajectory.segments)
check(segments > 10, f"the trajectory has {segments} segments")

# Bad input: a 422 problem naming the field.
r = create_plan.sync_detailed(client=client, body=PlanRequest(params=ParamsInput(vmax_mps=-1.0)))
check(
    r.status_code == 422
    and isinstance(r.parsed, Problem)
    and r.parsed.errors[0].pointer == "/params/vmax_mps",
    "a bad vmax_mps is a 422 naming /params/vmax_mps",
)

# The event stream is text; its last event is `done`.
r = plan_events.sync_detailed(client=client, id=job_id)
text = r.parsed if isinstance(r.parsed, str) else r.content.decode()
check(r.status_code == 200 and "event: done" in text, "the event stream ends with a done event")

# A plot.
r = plan_plot.sync_detailed(client=client, id=job_id, file="scene.svg")
check(r.status_code == 200 and "<svg" in r.content.decode(), "scene.svg is an SVG")

# The geographic exports: the names are an enum the client offers, and the KMZ comes back as bytes.
EXPORTS = ["mission.plan", "mission.waypoints", "route.geojson", "route.kml", "setpoints.csv", "wayline.kmz"]
check(sorted(n.value for n in PlanExportName) == EXPORTS, "the export names are an enum of the six files")
r = plan_export.sync_detailed(client=client, id=job_id, name=PlanExportName("wayline.kmz"))
check(
    r.status_code == 200 and isinstance(r.parsed, File) and r.parsed.payload.read(4) == b"PK\x03\x04",
    "wayline.kmz parses as a File of bytes (a zip)",
)

# A crane of other dimensions: only the fields given are sent.
body = QuayCraneParams(outreach_m=50.0, apex_height_m=62.0, boom_height_m=42.0)
check(sorted(body.to_dict()) == ["apex_height_m", "boom_height_m", "outreach_m"],
      "a crane request sends only the fields set")
r = quay_crane_scene.sync_detailed(client=client, body=body)
check(
    isinstance(r.parsed, Scene) and len(r.parsed.vulnerable_points) == 40,
    "a parametric crane parses as a Scene with 40 points",
)
kinds = sorted({type(o).__name__ for o in r.parsed.obstacles})
check(all(k.endswith("Obstacle") for k in kinds), f"obstacles parse as named variants {kinds}")
