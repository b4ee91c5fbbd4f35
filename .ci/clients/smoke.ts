// CI only (.ci/clients.sh): the TypeScript client generated from openapi/openapi.json by
// openapi-typescript, called through openapi-fetch against the release server at $BASE.
// Compiled with `tsc --strict` first, so a document that makes the README's request bodies fail to
// type-check fails here. Each step checks the answer, not only the status.
import createClient from "openapi-fetch";
import type { paths } from "./gen/schema.js";

const base = process.env.BASE;
if (!base) throw new Error("BASE is not set");
const api = createClient<paths>({ baseUrl: base });

function check(ok: boolean, what: string): void {
  if (!ok) throw new Error(`typescript client: ${what}`);
  console.log(`ok - ${what}`);
}

// A plan, held with ?wait until it is final.
const posted = await api.POST("/v1/plans", {
  body: { scene: "default", method: "quayplan", params: { seed: 7 } },
});
check(posted.response.status === 202 && posted.data !== undefined, "POST /v1/plans answers 202");
const id = posted.data?.id ?? "";
const job = await api.GET("/v1/plans/{id}", {
  params: { path: { id }, query: { wait: 60 } },
});
check(job.data?.status === "succeeded", "GET /v1/plans/{id}?wait=60 holds until the job succeeded");
const segments = job.data?.result?.trajectory.segments.length ?? 0;
check(segments > 10, `the trajectory has ${segments} segments`);

// Bad input: a 422 problem naming the field.
const bad = await api.POST("/v1/plans", { body: { params: { vmax_mps: -1 } } });
check(
  bad.response.status === 422 && bad.error?.errors?.[0]?.pointer === "/params/vmax_mps",
  "a bad vmax_mps is a 422 naming /params/vmax_mps",
);

// The event stream is text; its last event is `done`.
const events = await api.GET("/v1/plans/{id}/events", {
  params: { path: { id } },
  parseAs: "text",
});
check((events.data ?? "").includes("event: done"), "the event stream ends with a done event");

// A plot.
const plot = await api.GET("/v1/plans/{id}/plots/{file}", {
  params: { path: { id, file: "scene.svg" } },
  parseAs: "text",
});
check((plot.data ?? "").includes("<svg"), "scene.svg is an SVG");

// The geographic exports: `name` is the union of the six file names (an exhaustive record of
// them type-checks, a wrong name does not), and the KMZ is read as bytes.
type ExportName = paths["/v1/plans/{id}/exports/{name}"]["get"]["parameters"]["path"]["name"];
const exportNames: Record<ExportName, true> = {
  "mission.plan": true,
  "mission.waypoints": true,
  "wayline.kmz": true,
  "route.geojson": true,
  "route.kml": true,
  "setpoints.csv": true,
};
// @ts-expect-error: not an export name
const notAnExport: ExportName = "mission.kmz";
check(Object.keys(exportNames).length === 6 && notAnExport.length > 0, "the export names are a union of the six files");
const kmz = await api.GET("/v1/plans/{id}/exports/{name}", {
  params: { path: { id, name: "wayline.kmz" } },
  parseAs: "arrayBuffer",
});
const kmzBytes = new Uint8Array(kmz.data ?? new ArrayBuffer(0));
check(kmzBytes[0] === 0x50 && kmzBytes[1] === 0x4b && kmzBytes.length > 100, "wayline.kmz comes back as bytes (a zip)");

// The README's request bodies type-check: a crane of other dimensions (every field optional)
// and a scene with a box obstacle (a named variant, told apart by `type`).
const crane = await api.POST("/v1/scenes/quay-crane", {
  body: { outreach_m: 50, apex_height_m: 62, boom_height_m: 42 },
});
check(crane.data?.vulnerable_points.length === 40, "a parametric crane has 40 points");
const scene = crane.data;
if (scene === undefined) throw new Error("no scene");
const first = scene.obstacles[0];
check(first !== undefined && first.type === "box" && first.center.length === 3, "obstacle 0 is a box");
const planned = await api.POST("/v1/plans", {
  params: { query: { wait: 60 } },
  body: {
    scene: {
      obstacles: [{ type: "box", center: [0, 0, 20], half_extents: [1, 1, 20] }],
      vulnerable_points: [{ id: "P1", position: [1, 0, 10], normal: [1, 0, 0], standoff_m: 4 }],
      start: [10, -10, 0],
      end: [10, 10, 0],
      volume: { min: [-20, -30, 0], max: [50, 30, 60] },
      safety_margin_m: 1,
    },
  },
});
check(planned.response.status === 200, "a plan of a custom scene finishes within ?wait");
