// OpenAPI 3.1 description of the API. The operations and the service's own
// bodies (jobs, sweeps, health, nodes) are kept here next to the routes; every
// spec, result, summary, table and error the codec reads or writes is the
// codec's own JSON Schema (codec/schema.hpp), made from the tables its parsers
// and serialisers use. The server tests validate every response they get
// against this document. Paths are relative to the server URL, which is the
// API prefix (filled in below from api_paths.hpp).
#include <algorithm>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "api_paths.hpp"
#include "controllers.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/codec/schema.hpp"

namespace otoc::server {

namespace {

const char* kDocument = R"json({
  "openapi": "3.1.0",
  "info": {
    "title": "otoc-server",
    "version": "(otoc's, filled in at start)",
    "description": "Optimal control of evolutionary dynamics with environmental feedback (Paarporn et al., CDC 2018) as a service. Jobs solve control problems asynchronously; simulate and regime answer at once. Specs and results are those of SPEC section 5. Errors are application/problem+json (RFC 9457). One canonical path per route: a trailing slash (/jobs/) is 404.",
    "contact": {
      "name": "otoc"
    },
    "license": {
      "name": "MIT",
      "identifier": "MIT"
    }
  },
  "servers": [],
  "security": [{}, {"bearer": []}],
  "components": {
    "securitySchemes": {
      "bearer": {
        "type": "http",
        "scheme": "bearer",
        "description": "Needed on every route but /health when the server runs with --api-token."
      }
    },
    "parameters": {
      "JobId": {
        "name": "id",
        "in": "path",
        "required": true,
        "schema": {"type": "string", "pattern": "^[0-9A-HJKMNP-TV-Z]{26}$"},
        "description": "Job id (26 characters, time-sortable)."
      },
      "SweepId": {
        "name": "id",
        "in": "path",
        "required": true,
        "schema": {"type": "string", "pattern": "^[0-9A-HJKMNP-TV-Z]{26}$"},
        "description": "Sweep id (26 characters, time-sortable)."
      },
      "PointIndex": {
        "name": "index",
        "in": "path",
        "required": true,
        "schema": {"type": "integer", "minimum": 0},
        "description": "A point's index (grid: first axis slowest)."
      },
      "PresetName": {
        "name": "name",
        "in": "path",
        "required": true,
        "schema": {"type": "string"},
        "example": "fig4a"
      }
    },
    "schemas": {
      "Sweep": {
        "type": "object",
        "additionalProperties": false,
        "description": "A sweep's status, counts of points by status, progress and ETA.",
        "required": ["id", "status", "problem", "preset", "created_at", "started_at", "finished_at", "mode", "keep", "axes", "points", "counts", "progress", "points_per_second", "eta_seconds", "cancel_requested", "links"],
        "properties": {"id": {"type": "string", "description": "The sweep's id (26 characters, time-sortable)."}, "status": {"enum": ["queued", "running", "succeeded", "failed", "cancelled"], "description": "succeeded once every point has finished (some may have failed: see counts)."}, "problem": {"enum": ["incentive", "propaganda", "awareness"], "description": "Its base's problem."}, "preset": {"type": ["string", "null"], "description": "The preset its base was given as ({\"preset\": name, ...}); null for a spec."}, "created_at": {"type": "string", "format": "date-time", "description": "When it was submitted."}, "started_at": {"type": ["string", "null"], "format": "date-time", "description": "When its first point started."}, "finished_at": {"type": ["string", "null"], "format": "date-time", "description": "When its last point finished."}, "mode": {"enum": ["grid", "zip"], "description": "grid: every combination of the axes (first axis slowest); zip: the axes side by side."}, "keep": {"enum": ["summary", "full"], "description": "summary: each point's table row; full: its whole result too."}, "axes": {"type": "array", "items": {"type": "object", "additionalProperties": false, "required": ["path", "spacing", "count"], "properties": {"path": {"type": "string", "description": "The JSON pointer into the base spec the axis sets."}, "spacing": {"enum": ["values", "linspace", "logspace"], "description": "How the axis was given."}, "count": {"type": "integer", "minimum": 1, "description": "Its number of values."}, "values": {"type": "array", "items": {"type": "number"}, "description": "Every value of the axis, in point order (GET /sweeps/{id}, not in lists or events)."}}}}, "document": {"$ref": "#/components/schemas/SweepDocument", "description": "The canonical sweep document (base with defaults, axes as given); GET /sweeps/{id} only."}, "points": {"type": "integer", "minimum": 1, "description": "Points in all."}, "counts": {"type": "object", "additionalProperties": false, "required": ["queued", "running", "succeeded", "failed", "cancelled"], "description": "Points by status.", "properties": {"queued": {"type": "integer", "minimum": 0}, "running": {"type": "integer", "minimum": 0}, "succeeded": {"type": "integer", "minimum": 0}, "failed": {"type": "integer", "minimum": 0}, "cancelled": {"type": "integer", "minimum": 0}}}, "progress": {"type": "object", "additionalProperties": false, "required": ["done", "total", "fraction"], "description": "Finished (succeeded or failed) points.", "properties": {"done": {"type": "integer", "minimum": 0}, "total": {"type": "integer", "minimum": 0}, "fraction": {"type": "number", "minimum": 0, "maximum": 1}}}, "points_per_second": {"type": ["number", "null"], "description": "Points finished per second since the sweep started on this node; null before the first."}, "eta_seconds": {"type": ["number", "null"], "description": "Seconds until the last point finishes at that rate; null when finished or unknown."}, "cancel_requested": {"type": "boolean", "description": "A DELETE cancelled its points not yet started."}, "links": {"type": "object", "additionalProperties": false, "required": ["self", "points", "events"], "properties": {"self": {"type": "string", "description": "A path under the server's URL."}, "points": {"type": "string", "description": "A path under the server's URL."}, "events": {"type": "string", "description": "A path under the server's URL."}}}}
      },
      "Problem": {
        "type": "object",
        "description": "Problem details (RFC 9457); members beyond these say more about the error.",
        "required": ["type", "title", "status", "detail"],
        "properties": {"type": {"type": "string", "description": "A URI naming the kind of error."}, "title": {"type": "string", "description": "The kind in words."}, "status": {"type": "integer", "minimum": 400, "maximum": 599, "description": "The HTTP status."}, "detail": {"type": "string", "description": "What went wrong."}, "instance": {"type": "string", "description": "The request's path."}, "errors": {"$ref": "#/components/schemas/FieldErrors", "description": "422: every bad member of the request, by JSON pointer."}}
      },
      "Progress": {
        "type": "object",
        "required": ["iterations", "restarts", "iterate"],
        "properties": {"iterations": {"type": "integer", "description": "K requested (solver.iterations)."}, "restarts": {"type": "integer", "description": "Restarts of the running (or, once finished, the last) solve; 0 or 1."}, "iterate": {"oneOf": [{"type": "null"}, {"$ref": "#/components/schemas/Iterate"}], "description": "While running: the latest iterate (null until the first, and again right after a restart). Finished: the summary's last iterate, step and backtracks null."}},
        "additionalProperties": false,
        "description": "How far the solve has come."
      },
      "JobError": {
        "type": "object",
        "description": "Why a job failed.",
        "required": ["type", "detail"],
        "properties": {"type": {"enum": ["invalid-spec", "breakdown", "invalid-stored-spec", "timeout", "solver-error", "lost"], "description": "breakdown: a numerical breakdown at u_0, so no iterate to report; timeout: stopped at --job-timeout, with its best control so far as summary and result; lost: the server (or the PostgreSQL node) running it stopped during each of its --max-attempts runs: killed, crashed or restarted."}, "detail": {"type": "string", "description": "What went wrong."}, "errors": {"$ref": "#/components/schemas/FieldErrors", "description": "invalid-spec and invalid-stored-spec: the bad members."}},
        "additionalProperties": false
      },
      "Job": {
        "type": "object",
        "required": ["id", "status", "problem", "created_at", "started_at", "finished_at", "attempts", "progress", "links"],
        "properties": {"id": {"type": "string", "description": "The job's id (26 characters, time-sortable)."}, "status": {"enum": ["queued", "running", "succeeded", "failed", "cancelled"], "description": "queued, running, then succeeded, failed or cancelled."}, "problem": {"enum": ["incentive", "propaganda", "awareness"], "description": "The spec's problem."}, "created_at": {"type": "string", "format": "date-time", "description": "When it was submitted."}, "started_at": {"type": ["string", "null"], "format": "date-time", "description": "When a worker last started it; null while queued."}, "finished_at": {"type": ["string", "null"], "format": "date-time", "description": "When it finished; null until then."}, "attempts": {"type": "integer", "description": "Times a worker started the job; more than 1 after a server restart."}, "progress": {"$ref": "#/components/schemas/Progress"}, "summary": {"$ref": "#/components/schemas/JobSummary", "description": "Once it has a solution (succeeded, or cancelled or timed out with its best control so far)."}, "error": {"$ref": "#/components/schemas/JobError", "description": "failed: why."}, "cancel_requested": {"const": true, "description": "Running, and a DELETE asked it to stop: it stops within an iteration."}, "links": {"type": "object", "additionalProperties": false, "required": ["self", "result", "events"], "properties": {"self": {"type": "string", "description": "A path under the server's URL."}, "result": {"type": "string", "description": "A path under the server's URL."}, "events": {"type": "string", "description": "A path under the server's URL."}}}, "spec": {"$ref": "#/components/schemas/ProblemSpec", "description": "GET /jobs?include=spec only: the spec as solved, every default filled in."}, "name": {"type": "string", "minLength": 1, "description": "Its name (PATCH); absent when none."}, "notes": {"type": "string", "minLength": 1, "description": "Its notes (PATCH); absent when none."}, "tags": {"type": "array", "minItems": 1, "items": {"type": "string"}, "description": "Its tags (PATCH); absent when none."}},
        "additionalProperties": false,
        "description": "A job: a solve, its status and progress, and its summary once it has a solution."
      },
      "JobAnnotation": {
        "type": "object",
        "additionalProperties": false,
        "description": "What PATCH /jobs/{id} sets: members left out stay, null clears one.",
        "properties": {"name": {"type": ["string", "null"], "maxLength": 200, "description": "A name for the job."}, "notes": {"type": ["string", "null"], "maxLength": 10000, "description": "Notes on the job."}, "tags": {"type": ["array", "null"], "maxItems": 32, "items": {"type": "string", "minLength": 1, "maxLength": 64, "pattern": "^[^,]*$"}, "description": "Its tags, each once (a repeat is dropped), in the order given; no comma (?tag=a,b lists them)."}}
      },
      "JobList": {
        "type": "object",
        "additionalProperties": false,
        "required": ["jobs", "next_cursor"],
        "description": "A page of jobs, newest first.",
        "properties": {"jobs": {"type": "array", "items": {"$ref": "#/components/schemas/Job"}}, "next_cursor": {"type": ["string", "null"], "description": "The cursor of the next page; null on the last."}}
      },
      "Preset": {
        "type": "object",
        "additionalProperties": false,
        "description": "One of the paper's examples.",
        "required": ["name", "kind", "description", "published_J", "published_theta", "paper_seconds", "links"],
        "properties": {"name": {"type": "string", "description": "Its name, for {\"preset\": name} wherever a spec is taken."}, "kind": {"enum": ["solve", "simulate"], "description": "solve: a problem spec; simulate: a simulation spec."}, "description": {"type": "string", "description": "The figure it reproduces."}, "published_J": {"type": ["number", "null"], "description": "J as the paper reports it."}, "published_theta": {"type": ["number", "null"], "description": "Theta as the paper reports it."}, "paper_seconds": {"type": ["number", "null"], "description": "The paper's reported solve time."}, "links": {"type": "object", "additionalProperties": false, "required": ["self"], "properties": {"self": {"type": "string", "description": "A path under the server's URL."}}}, "spec": {"oneOf": [{"$ref": "#/components/schemas/ProblemSpec"}, {"$ref": "#/components/schemas/SimulationSpec"}], "description": "GET /presets/{name} and GET /presets?include=spec: its spec."}}
      },
      "SweepList": {
        "type": "object",
        "additionalProperties": false,
        "required": ["sweeps", "next_cursor"],
        "description": "A page of sweeps, newest first.",
        "properties": {"sweeps": {"type": "array", "items": {"$ref": "#/components/schemas/Sweep"}}, "next_cursor": {"type": ["string", "null"], "description": "The cursor of the next page; null on the last."}}
      },
      "SweepPoint": {
        "type": "object",
        "additionalProperties": false,
        "required": ["index", "status", "spec", "summary", "links"],
        "description": "One point of a sweep.",
        "properties": {"index": {"type": "integer", "minimum": 0, "description": "The point's index (grid: first axis slowest)."}, "status": {"enum": ["queued", "running", "succeeded", "failed", "cancelled"], "description": "The point's status."}, "spec": {"$ref": "#/components/schemas/ProblemSpec", "description": "The point's problem spec: the base with the point's axis values."}, "summary": {"oneOf": [{"type": "null"}, {"$ref": "#/components/schemas/SweepRow"}], "description": "Its table row; null until it has finished."}, "links": {"type": "object", "additionalProperties": false, "required": ["self", "result", "sweep"], "properties": {"self": {"type": "string", "description": "A path under the server's URL."}, "result": {"type": "string", "description": "A path under the server's URL."}, "sweep": {"type": "string", "description": "A path under the server's URL."}}}}
      },
      "PresetList": {
        "type": "object",
        "additionalProperties": false,
        "required": ["presets"],
        "description": "The paper's examples; their specs with ?include=spec.",
        "properties": {"presets": {"type": "array", "items": {"$ref": "#/components/schemas/Preset"}}}
      },
      "Node": {
        "type": "object",
        "additionalProperties": false,
        "required": ["id", "role", "workers"],
        "description": "A node of the service.",
        "properties": {"id": {"type": "string", "description": "Its --node-id (local without PostgreSQL)."}, "role": {"enum": ["all", "api", "worker"], "description": "Its --role."}, "workers": {"type": "integer", "minimum": 0, "description": "Its solver threads."}, "store": {"enum": ["sqlite", "postgresql"], "description": "Where it keeps jobs."}, "lease_seconds": {"type": "number", "description": "PostgreSQL: its --lease-seconds."}, "running": {"type": "integer", "minimum": 0, "description": "Jobs it is running."}, "started_ms": {"type": "integer", "description": "When it started, ms since the epoch."}, "heartbeat_ms": {"type": "integer", "description": "Its last heartbeat, ms since the epoch."}, "self": {"type": "boolean", "description": "The node that answered."}}
      },
      "NodeList": {
        "type": "object",
        "additionalProperties": false,
        "required": ["nodes"],
        "description": "The live nodes.",
        "properties": {"nodes": {"type": "array", "items": {"$ref": "#/components/schemas/Node"}}}
      },
      "Health": {
        "type": "object",
        "additionalProperties": false,
        "required": ["status", "version"],
        "description": "Liveness and the store's state.",
        "properties": {"status": {"enum": ["ok", "degraded", "stopping"], "description": "ok (200); degraded: the store is unavailable, stopping: shutting down (503)."}, "version": {"type": "string", "description": "otoc's version."}, "detail": {"type": "string", "description": "stopping: what that means."}, "store": {"enum": ["ok", "unavailable"], "description": "The job store's state."}, "uptime_s": {"type": "number", "minimum": 0, "description": "Seconds since the server started."}, "workers": {"type": "integer", "minimum": 0, "description": "Solver threads."}, "queue_depth": {"type": "integer", "minimum": 0, "description": "Jobs waiting."}, "running": {"type": "integer", "minimum": 0, "description": "Jobs running."}, "node": {"$ref": "#/components/schemas/Node"}}
      },
      "Deleted": {
        "type": "object",
        "additionalProperties": false,
        "description": "The job or sweep was deleted meanwhile.",
        "properties": {"id": {"type": "string", "description": "The job's id."}}
      },
      "Shutdown": {
        "type": "object",
        "additionalProperties": false,
        "required": ["detail"],
        "description": "The server is stopping; reconnect later.",
        "properties": {"detail": {"type": "string", "description": "What that means."}}
      }
    },
    "responses": {
      "Error": {
        "description": "Problem details",
        "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}
      }
    }
  },
  "paths": {
    "/jobs": {
      "post": {
        "operationId": "submitJob",
        "parameters": [{"name": "Idempotency-Key", "in": "header", "schema": {"type": "string", "maxLength": 255}, "description": "Same key and body: the same job again; same key, other body: 422."}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ProblemRequest"}}}},
        "responses": {"202": {"description": "Accepted and stored; Location names the job.", "headers": {"Location": {"schema": {"type": "string"}}}, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "411": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}, "503": {"description": "Queue full or shutting down; see Retry-After.", "headers": {"Retry-After": {"schema": {"type": "integer"}}}, "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}},
        "tags": ["jobs"],
        "description": "Validate, store durably and enqueue a solve.",
        "summary": "Submit a solve"
      },
      "get": {
        "operationId": "listJobs",
        "parameters": [{"name": "status", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated statuses to keep."}, {"name": "limit", "in": "query", "schema": {"type": "integer", "minimum": 1, "maximum": 1000, "default": 50}}, {"name": "cursor", "in": "query", "schema": {"type": "string"}, "description": "next_cursor of the previous page."}, {"name": "include", "in": "query", "schema": {"enum": ["spec"]}, "description": "spec: each job with its spec as solved."}, {"name": "problem", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated problems to keep (incentive, propaganda, awareness)."}, {"name": "method", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated solver methods to keep (hill_climb, lbfgsb), as the spec solved says."}, {"name": "convergence", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated verdicts to keep (converged, not_converged, undetermined), as the summary says; a job without a summary has none."}, {"name": "tag", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated tags a job must all carry."}, {"name": "q", "in": "query", "schema": {"type": "string", "maxLength": 200}, "description": "Text to find, in any case, in a job's name, notes, tags, request preset, problem, status, method or verdict (also written with a space: not converged)."}, {"name": "range", "in": "query", "schema": {"type": "array", "items": {"type": "string"}, "maxItems": 20}, "style": "form", "explode": true, "description": "POINTER:LO:HI, repeatable: a number at the JSON pointer within [LO, HI] (either end may be left out). The pointer is into the spec as solved (/game/theta, /objective/C2, /control/u_max) or the summary (/summary/J); a job without a number there does not match.", "example": ["/game/theta:0.2:0.8"]}, {"name": "sort", "in": "query", "schema": {"type": "string"}, "description": "A JSON pointer as in range: the jobs ordered by the number there over every match (jobs without one last, equal ones newest first); the cursor then holds the last key. Without sort: newest first.", "example": "/summary/J"}, {"name": "order", "in": "query", "schema": {"enum": ["asc", "desc"], "default": "desc"}, "description": "With sort: ascending or descending."}],
        "responses": {"200": {"description": "A page of jobs", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobList"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "Jobs, newest first, or sorted by a number (sort); filtered by status, problem, method, convergence, tag, text (q) and ranges by JSON pointer, over every stored job. A bad filter is a 400 naming its parameter.",
        "summary": "List and search jobs"
      }
    },
    "/jobs/{id}": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJob",
        "responses": {"200": {"description": "The job", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "Status and progress; Retry-After while queued or running.",
        "summary": "A job's status"
      },
      "patch": {
        "operationId": "annotateJob",
        "requestBody": {"required": true, "content": {"application/merge-patch+json": {"schema": {"$ref": "#/components/schemas/JobAnnotation"}}, "application/json": {"schema": {"$ref": "#/components/schemas/JobAnnotation"}}}},
        "responses": {"200": {"description": "The job with its annotation", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "Set a job's name, notes and tags, in any status, as a JSON merge patch (RFC 7396): a member left out stays, null clears it. Durable before it answers; kept when a running job ends. 422 names each bad member by its pointer (/name, /tags/2).",
        "summary": "Name, annotate and tag a job"
      },
      "delete": {
        "operationId": "deleteJob",
        "responses": {"200": {"description": "Was queued; now cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "202": {"description": "Running; cancel requested", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "204": {"description": "Finished job deleted"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "Cancel a queued job (200) or a running one within an iteration (202); delete a finished one (204).",
        "summary": "Cancel or delete a job"
      }
    },
    "/jobs/{id}/result": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJobResult",
        "parameters": [{"name": "fields", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated top-level members to keep (J, theta, status always stay), e.g. fields=trajectory. An unknown member is a 400."}, {"name": "exclude", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated members to drop; dots reach inside, e.g. exclude=history,trajectory.lambda. An unknown member is a 400."}],
        "responses": {"200": {"description": "The result (SPEC section 5); with ?fields= or ?exclude=, the members chosen.", "content": {"application/json": {"schema": {"anyOf": [{"$ref": "#/components/schemas/SolveResult"}, {"$ref": "#/components/schemas/SolveResultPart"}, {"$ref": "#/components/schemas/LegacySolveResult"}]}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "The full result of a finished job.",
        "summary": "A job's result"
      }
    },
    "/jobs/{id}/spec": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJobSpec",
        "responses": {"200": {"description": "SPEC section 5 problem spec", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ProblemSpec"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["jobs"],
        "description": "The job's problem spec as solved, every default filled in.",
        "summary": "A job's spec"
      }
    },
    "/jobs/{id}/events": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "jobEvents",
        "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}, "x-events": {"status": {"$ref": "#/components/schemas/Job"}, "iteration": {"$ref": "#/components/schemas/Iterate"}, "states": {"$ref": "#/components/schemas/Trajectory"}, "restart": {"$ref": "#/components/schemas/Restart"}, "done": {"$ref": "#/components/schemas/Job"}, "deleted": {"$ref": "#/components/schemas/Deleted"}, "shutdown": {"$ref": "#/components/schemas/Shutdown"}}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "204": {"description": "The client saw the stream's last event: nothing more will come (EventSource stops reconnecting)."}},
        "tags": ["jobs"],
        "description": "Server-Sent Events, SSE id = the job's event sequence number (only grows). 'status' (a Job: first, when the job starts running, and in place of events a slow client missed), 'iteration' (an Iterate), 'states' (a Trajectory: u_0's states at 2001 grid points at most, t = 0 and T_f included, once per attempt before its first iteration, so a client can draw them before the result; a stream served by a node that does not run the job leaves it out), 'restart' (a Restart, before the new attempt's first iteration: reset on it), then 'done' (the final Job), or 'deleted' / 'shutdown'. Every event has its own id, the job's event sequence number (only grows); done's is one past the last. A reconnect with Last-Event-ID gets every retained event after it, also after the job ended (or, when the ring no longer has them, the status); at or past done's id, 204 No Content, so that an EventSource stops. A fresh connection to a finished job gets its status and done.",
        "summary": "A job's events",
        "parameters": [{"name": "Last-Event-ID", "in": "header", "required": false, "schema": {"type": "string"}, "description": "The id of the last event a client saw (an EventSource sends it when it reconnects)."}]
      }
    },
    "/sweeps": {
      "post": {
        "operationId": "submitSweep",
        "parameters": [{"name": "Idempotency-Key", "in": "header", "required": false, "schema": {"type": "string", "maxLength": 255}}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SweepDocument"}}}},
        "responses": {"202": {"description": "Accepted; Location names the sweep", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "Submit a parameter sweep (docs/sweeps.md): every point is built and validated first (422 names the axis value, e.g. /axes/1/values/3); stored once; its points run on the job workers, which take a queued job before the next point. Idempotency-Key as for jobs.",
        "summary": "Submit a sweep"
      },
      "get": {
        "operationId": "listSweeps",
        "responses": {"200": {"description": "Sweeps", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SweepList"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "Sweeps, newest first: {sweeps: [Sweep], next_cursor}. ?status=queued,running filters; ?limit= 1-1000 (50); ?cursor= the next_cursor of the page before. Finished sweeps fall under retention as jobs do.",
        "summary": "List sweeps"
      }
    },
    "/sweeps/{id}": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "getSweep",
        "responses": {"200": {"description": "Sweep", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "A sweep's status, counts of points by status, progress, ETA and links.",
        "summary": "A sweep's status"
      },
      "delete": {
        "operationId": "deleteSweep",
        "responses": {"200": {"description": "Cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "204": {"description": "Deleted"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "Unfinished: cancels the points not yet started (running ones finish and are kept), 200 + Sweep. Finished: deletes it and its points, 204.",
        "summary": "Cancel or delete a sweep"
      }
    },
    "/sweeps/{id}/points": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "sweepPoints",
        "parameters": [{"name": "format", "in": "query", "schema": {"enum": ["json", "csv"]}}, {"name": "columns", "in": "query", "schema": {"type": "string"}}],
        "responses": {"200": {"description": "The table", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SweepTable"}}, "text/csv": {"schema": {"$ref": "#/components/schemas/SweepCsv"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "The finished points so far, in index order: {columns: {index: [...], <axis path>: [...], status, J, theta, ...}}. ?format=csv or Accept: text/csv for CSV with a header row; ?columns=index,J chooses.",
        "summary": "A sweep's table"
      }
    },
    "/sweeps/{id}/points/{index}": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}, {"$ref": "#/components/parameters/PointIndex"}],
      "get": {
        "operationId": "sweepPoint",
        "responses": {"200": {"description": "The point", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SweepPoint"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "One point: {index, status, spec, summary (its table row, null until finished), links.result}.",
        "summary": "One point of a sweep"
      }
    },
    "/sweeps/{id}/points/{index}/result": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}, {"$ref": "#/components/parameters/PointIndex"}],
      "get": {
        "operationId": "sweepPointResult",
        "responses": {"200": {"description": "Result; one an earlier release stored, as it was stored.", "content": {"application/json": {"schema": {"anyOf": [{"$ref": "#/components/schemas/SolveResult"}, {"$ref": "#/components/schemas/LegacySolveResult"}]}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}},
        "tags": ["sweeps"],
        "description": "The point's full result (SPEC section 5): stored with keep = full, otherwise solved again from its spec (a solve is deterministic: the same numbers). 409 until it has succeeded.",
        "summary": "A point's result"
      }
    },
    "/sweeps/{id}/events": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "sweepEvents",
        "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}, "x-events": {"progress": {"$ref": "#/components/schemas/Sweep"}, "done": {"$ref": "#/components/schemas/Sweep"}, "deleted": {"$ref": "#/components/schemas/Deleted"}}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "204": {"description": "The client saw the stream's last event: nothing more will come (EventSource stops reconnecting)."}},
        "tags": ["sweeps"],
        "description": "Server-Sent Events: 'progress' (a Sweep, at most every 250 ms and only when it changed), then 'done' (the final Sweep) or 'deleted'. Progress events are snapshots with ids 1, 2, ... (numbered on from a numeric Last-Event-ID); done's id is \"done\". A reconnect with Last-Event-ID done to a finished sweep gets 204 No Content, so that an EventSource stops; any other gets done.",
        "summary": "A sweep's events",
        "parameters": [{"name": "Last-Event-ID", "in": "header", "required": false, "schema": {"type": "string"}, "description": "The id of the last event a client saw (an EventSource sends it when it reconnects)."}]
      }
    },
    "/simulate": {
      "post": {
        "operationId": "simulate",
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SimulationRequest"}}}},
        "responses": {"200": {"description": "trajectory and regime", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SimulationResult"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}},
        "tags": ["models"],
        "description": "Uncontrolled or fixed-control dynamics, at most 100000 steps.",
        "summary": "Simulate"
      }
    },
    "/regime": {
      "post": {
        "operationId": "regime",
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/RegimeRequest"}}}},
        "responses": {"200": {"description": "label, outcome, fixed points", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/RegimeResult"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}},
        "tags": ["models"],
        "description": "Classify a game (SPEC section 4).",
        "summary": "Classify a game"
      }
    },
    "/defaults": {
      "get": {
        "operationId": "getDefaults",
        "responses": {"200": {"description": "defaults", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Defaults"}}}}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["models"],
        "description": "Every default of a problem or simulation spec, per problem and model, and the pointers that have none (required).",
        "summary": "Every default"
      }
    },
    "/presets": {
      "get": {
        "operationId": "listPresets",
        "parameters": [{"name": "include", "in": "query", "schema": {"enum": ["spec"]}, "description": "spec: each preset with its spec, as GET /presets/{name} gives it."}],
        "responses": {"200": {"description": "presets", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/PresetList"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["models"],
        "description": "The paper's examples; with ?include=spec each with its spec.",
        "summary": "List presets"
      }
    },
    "/presets/{name}": {
      "parameters": [{"$ref": "#/components/parameters/PresetName"}],
      "get": {
        "operationId": "getPreset",
        "responses": {"200": {"description": "preset", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Preset"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}},
        "tags": ["models"],
        "description": "One preset with its spec.",
        "summary": "One preset"
      }
    },
    "/health": {
      "get": {
        "operationId": "health",
        "security": [{}],
        "responses": {"200": {"description": "ok", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Health"}}}}, "503": {"description": "store unavailable", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Health"}}}}},
        "tags": ["service"],
        "description": "Liveness and store check, and this node (id, role, workers); never needs the token.",
        "summary": "Health"
      }
    },
    "/metrics": {
      "get": {
        "operationId": "metrics",
        "responses": {"200": {"description": "metrics", "content": {"text/plain": {"schema": {"type": "string"}}}}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["service"],
        "description": "Prometheus text: queue depth, running, totals by outcome, solve-time histogram.",
        "summary": "Prometheus metrics"
      }
    },
    "/nodes": {
      "get": {
        "operationId": "listNodes",
        "responses": {"200": {"description": "nodes", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/NodeList"}}}}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["service"],
        "description": "The live nodes on this server's PostgreSQL database (a heartbeat within their lease): id, role, workers, running jobs, started and last heartbeat (ms since the epoch). Without --database-url: this node alone.",
        "summary": "List nodes"
      }
    },
    "/openapi.json": {
      "get": {
        "operationId": "openapi",
        "responses": {"200": {"description": "OpenAPI 3.1", "content": {"application/json": {"schema": {"type": "object"}}}}, "401": {"$ref": "#/components/responses/Error"}},
        "tags": ["service"],
        "description": "This document.",
        "summary": "This document"
      }
    }
  },
  "tags": [{"name": "jobs", "description": "Solves, run asynchronously: submit, poll or stream, read the result."}, {"name": "sweeps", "description": "Parameter sweeps: many solves over axes of a base spec, as a table."}, {"name": "models", "description": "Answered at once: simulations, regimes, the defaults and the paper's presets."}, {"name": "service", "description": "Health, metrics, nodes and this document."}]
})json";

using nlohmann::json;

json header(const char* type, const char* description) {
  return {{"schema", {{"type", type}}}, {"description", description}};
}

json problem_with(const char* description, const json& headers) {
  return {
      {"description", description},
      {"headers", headers},
      {"content",
       {{"application/problem+json", {{"schema", {{"$ref", "#/components/schemas/Problem"}}}}}}}};
}

// The answers every operation can get from the HTTP layer, whatever its
// route: added here rather than repeated by hand on each.
void add_protocol_answers(json& d) {
  auto& comp = d["components"];
  comp["headers"] = {
      {"Retry-After", header("integer", "Seconds to wait before trying again.")},
      {"Idempotent-Replayed",
       header("string", "\"true\" when the answer is the earlier one for this Idempotency-Key.")},
      {"WWW-Authenticate", header("string", "Bearer: the token scheme this server wants.")},
      {"Allow", header("string", "The methods the route takes.")}};
  comp["responses"]["Unauthorized"] =
      problem_with("Missing or wrong bearer token.",
                   {{"WWW-Authenticate", {{"$ref", "#/components/headers/WWW-Authenticate"}}}});
  comp["responses"]["MethodNotAllowed"] =
      problem_with("The route exists but not with this method.",
                   {{"Allow", {{"$ref", "#/components/headers/Allow"}}}});
  comp["responses"]["Unavailable"] =
      problem_with("Too many connections or event streams, queue full, or shutting down.",
                   {{"Retry-After", {{"$ref", "#/components/headers/Retry-After"}}}});
  const json error = {{"$ref", "#/components/responses/Error"}};
  for (auto& [path, item] : d["paths"].items()) {
    for (auto& [method, op] : item.items()) {
      if (!op.is_object() || !op.contains("responses")) continue;
      auto& r = op["responses"];
      r["400"] = r.value("400", error);  // a bad Host, framing or query
      r["401"] = {{"$ref", "#/components/responses/Unauthorized"}};
      r["405"] = {{"$ref", "#/components/responses/MethodNotAllowed"}};
      r["408"] = error;  // headers and body not in within --request-timeout
      r["414"] = error;  // request line over 8 KiB
      if (!r.contains("503")) r["503"] = {{"$ref", "#/components/responses/Unavailable"}};
      if (method == "post") {
        for (const char* code : {"411", "413", "415"}) r[code] = error;
        if (r.contains("202"))
          r["202"]["headers"]["Idempotent-Replayed"] = {
              {"$ref", "#/components/headers/Idempotent-Replayed"}};
      }
      if (r.contains("409") && r["409"].contains("$ref"))
        r["409"] = problem_with("Not finished yet (Retry-After), or cancelled before it ran.",
                                {{"Retry-After", {{"$ref", "#/components/headers/Retry-After"}}}});
    }
  }
  auto& status = d["paths"]["/jobs/{id}"]["get"]["responses"]["200"];
  status["headers"]["Retry-After"] = {{"$ref", "#/components/headers/Retry-After"}};
}

void collect_refs(const json& node, std::set<std::string>& out) {
  if (node.is_object()) {
    for (const auto& [key, value] : node.items()) {
      if (key == "$ref" && value.is_string()) out.insert(value.get<std::string>());
      collect_refs(value, out);
    }
  } else if (node.is_array()) {
    for (const auto& value : node) collect_refs(value, out);
  }
}

void not_required(json& schema, const char* key) {
  auto& required = schema["required"];
  required.erase(std::remove(required.begin(), required.end(), key), required.end());
}

// The codec's schemas as components, those the document reaches: what the
// codec also writes elsewhere (the CLI's documents) is left out, so that no
// component goes unused.
void add_codec_schemas(json& d) {
  const std::string prefix = "#/components/schemas/";
  auto codec = codec::schemas(prefix);
  json& schemas = d["components"]["schemas"];
  for (const auto& [name, schema] : codec)
    if (schemas.contains(name)) throw std::logic_error("openapi: two schemas named " + name);
  for (const char* name : {"JobSummary", "SolveResultPart", "LegacySolveResult"})
    if (codec.count(name))
      throw std::logic_error(std::string("openapi: two schemas named ") + name);
  std::set<std::string> reached, seen;
  collect_refs(d, reached);
  while (reached != seen) {
    seen = reached;
    for (const auto& ref : seen)
      if (ref.rfind(prefix, 0) == 0)
        if (auto it = codec.find(ref.substr(prefix.size())); it != codec.end())
          collect_refs(it->second, reached);
  }
  // A job's summary is the solve's, with what a job adds; its provenance is
  // its result's.
  json job = codec.at("SolveSummary");
  job["description"] =
      "A job's solve in figures: the solve's summary (SolveSummary, as a sweep's rows have it), "
      "what was integrated and the K requested. Its provenance is in the result.";
  for (const char* key : {"otoc_version", "otoc_commit", "spec_sha256"}) {
    job["properties"].erase(key);
    not_required(job, key);
  }
  // Jobs solved by otoc 0.1.0 before it kept gradient_norm have none, and
  // none is made up for them.
  job["properties"]["gradient_norm"] = {
      {"type", {"number", "null"}},
      {"description",
       "Its gradient_norm (see the result's); null for a job solved by otoc 0.1.0 before it "
       "kept gradient_norm, where it is not known."}};
  job["properties"]["coordinates"] = {{"enum", {"plain", "logit"}},
                                      {"description", "What was integrated."}};
  job["properties"]["iterations"] = {
      {"type", "integer"}, {"minimum", 0}, {"description", "K requested (solver.iterations)."}};
  job["properties"]["breakdown"] = {
      {"type", "string"},
      {"description",
       "solver_status breakdown only: what broke down after the last sound iterate."}};
  job["required"].push_back("coordinates");
  job["required"].push_back("iterations");
  codec["JobSummary"] = std::move(job);
  auto& gradient = codec.at("SolveResult")["properties"]["gradient_norm"];
  gradient["description"] = gradient.value("description", "") +
                            " Also null in a job's result stored by otoc 0.1.0 before it kept "
                            "gradient_norm, where it is not known.";
  // What ?fields= or ?exclude= leave of a result: its members, J, theta and
  // status always among them.
  json part = codec.at("SolveResult");
  part["description"] =
      "A result with ?fields= or ?exclude=: the members chosen (J, theta and "
      "status always), each as in SolveResult.";
  part["required"] = {"J", "theta", "status"};
  // ?exclude= reaches inside (trajectory.lambda): no member of a part is required.
  for (auto& [key, member] : part["properties"].items()) member.erase("required");
  codec["SolveResultPart"] = std::move(part);
  // A result stored whole by otoc 0.1.0 is sent as it was stored. That
  // release wrote no provenance, and in its first form no gradient_norm,
  // convergence verdict or gradient passes; none of them can be filled in
  // truthfully on read (they need a solve, or would name today's build), so
  // they are optional in it, and described as such.
  json legacy = codec.at("SolveResult");
  legacy["description"] =
      "A job's result stored by otoc 0.1.0, sent as stored: a SolveResult without the provenance "
      "(otoc_version, otoc_commit, spec_sha256), which 0.1.0 never wrote, and possibly without "
      "gradient_norm, convergence, convergence_reason and stats.gradient_passes, which it did "
      "not always write. Every result solved by otoc 0.2.0 or later is a full SolveResult.";
  auto optional = [](json& schema, std::initializer_list<const char*> keys) {
    for (const char* key : keys) {
      not_required(schema, key);
      auto& member = schema["properties"][key];
      member["description"] =
          member.value("description", "") + " May be absent from a result stored by otoc 0.1.0.";
    }
  };
  optional(legacy, {"gradient_norm", "convergence", "convergence_reason", "otoc_version",
                    "otoc_commit", "spec_sha256"});
  json stats = codec.at("SolveStats");
  optional(stats, {"gradient_passes"});
  stats["description"] = legacy["properties"]["stats"].value("description", "");
  legacy["properties"]["stats"] = std::move(stats);
  codec["LegacySolveResult"] = std::move(legacy);
  for (auto& [name, schema] : codec)
    if (reached.count(prefix + name)) schemas[name] = std::move(schema);
  for (const auto& ref : reached)
    if (ref.rfind(prefix, 0) == 0 && !schemas.contains(ref.substr(prefix.size())))
      throw std::logic_error("openapi: no schema for " + ref);
}

}  // namespace

const std::string& openapi_document() {
  // Parsed once so that a typo above fails loudly at first use, and served compact.
  static const std::string doc = [] {
    auto d = nlohmann::json::parse(kDocument);
    d["servers"] = {{{"url", std::string(kApiPrefix)}}};
    // The contract's version is otoc's (CHANGELOG.md says what each changed).
    d["info"]["version"] = codec::version();
    d["info"]["x-otoc-commit"] = codec::commit();
    add_codec_schemas(d);
    add_protocol_answers(d);
    return d.dump();
  }();
  return doc;
}

}  // namespace otoc::server
