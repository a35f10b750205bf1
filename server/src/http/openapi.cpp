// OpenAPI 3.1 description of the API. Kept by hand next to the routes; the
// server tests call every operation listed here and check that it answers
// with one of the statuses it documents. Paths are relative to the server
// URL, which is the API prefix (filled in below from api_paths.hpp).
#include <nlohmann/json.hpp>

#include "api_paths.hpp"
#include "controllers.hpp"

namespace otoc::server {

namespace {

const char* kDocument = R"json({
  "openapi": "3.1.0",
  "info": {
    "title": "otoc-server",
    "version": "1.0.0",
    "description": "Optimal control of evolutionary dynamics with environmental feedback (Paarporn et al., CDC 2018) as a service. Jobs solve control problems asynchronously; simulate and regime answer at once. Specs and results are those of SPEC section 5. Errors are application/problem+json (RFC 9457)."
  },
  "servers": [],
  "security": [{}, {"bearer": []}],
  "components": {
    "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer", "description": "Needed on every route but /health when the server runs with --api-token."}},
    "parameters": {
      "JobId": {"name": "id", "in": "path", "required": true, "schema": {"type": "string", "pattern": "^[0-9A-HJKMNP-TV-Z]{26}$"}, "description": "Job id (26 characters, time-sortable)."},
      "SweepId": {"name": "id", "in": "path", "required": true, "schema": {"type": "string", "pattern": "^[0-9A-HJKMNP-TV-Z]{26}$"}, "description": "Sweep id (26 characters, time-sortable)."},
      "PointIndex": {"name": "index", "in": "path", "required": true, "schema": {"type": "integer", "minimum": 0}, "description": "A point's index (grid: first axis slowest)."},
      "PresetName": {"name": "name", "in": "path", "required": true, "schema": {"type": "string"}, "example": "fig4a"}
    },
    "schemas": {
      "Sweep": {
        "type": "object",
        "required": ["id", "status", "points", "counts", "progress", "links"],
        "properties": {
          "id": {"type": "string"},
          "status": {"enum": ["queued", "running", "succeeded", "failed", "cancelled"]},
          "created_at": {"type": "string"}, "started_at": {"type": ["string", "null"]}, "finished_at": {"type": ["string", "null"]},
          "mode": {"enum": ["grid", "zip"]}, "keep": {"enum": ["summary", "full"]},
          "axes": {"type": "array", "items": {"type": "object", "properties": {"path": {"type": "string"}, "spacing": {"enum": ["values", "linspace", "logspace"]}, "count": {"type": "integer"}, "values": {"type": "array", "description": "Every value of the axis, in point order (GET /sweeps/{id}, not in lists or events)."}}}},
          "document": {"type": "object", "description": "The canonical sweep document (base with defaults, axes as given); GET /sweeps/{id} only."},
          "points": {"type": "integer"},
          "counts": {"type": "object", "properties": {"queued": {"type": "integer"}, "running": {"type": "integer"}, "succeeded": {"type": "integer"}, "failed": {"type": "integer"}, "cancelled": {"type": "integer"}}},
          "progress": {"type": "object", "properties": {"done": {"type": "integer"}, "total": {"type": "integer"}, "fraction": {"type": "number"}}},
          "points_per_second": {"type": ["number", "null"]},
          "eta_seconds": {"type": ["number", "null"]},
          "cancel_requested": {"type": "boolean"},
          "links": {"type": "object", "properties": {"self": {"type": "string"}, "points": {"type": "string"}, "events": {"type": "string"}}}
        }
      },
      "Problem": {
        "type": "object",
        "required": ["type", "title", "status", "detail"],
        "properties": {
          "type": {"type": "string"}, "title": {"type": "string"}, "status": {"type": "integer"},
          "detail": {"type": "string"}, "instance": {"type": "string"},
          "errors": {"type": "array", "items": {"$ref": "#/components/schemas/FieldError"}}
        }
      },
      "FieldError": {"type": "object", "required": ["pointer", "message"], "properties": {"pointer": {"type": "string", "example": "/game/theta"}, "message": {"type": "string"}}},
      "ProblemSpec": {"type": "object", "description": "A problem spec (SPEC section 5), or {\"preset\": name, \"overrides\": merge-patch}.", "additionalProperties": true, "properties": {"solver": {"$ref": "#/components/schemas/SolverOptions"}}},
      "InitialGuess": {
        "type": "object",
        "required": ["type"],
        "properties": {
          "type": {"enum": ["zero", "constant", "sign_feedback", "values"]},
          "value": {"type": "number", "description": "constant only."},
          "values": {"type": "array", "items": {"type": "number"}, "description": "values only: one per grid interval."},
          "threshold": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1, "description": "sign_feedback only: x_c of u_max sgn(x - x_c); default 1/(1+theta)."}
        }
      },
      "SolverOptions": {
        "type": "object",
        "description": "solver of a problem spec; every field has a default. Unknown fields are an error (named by JSON pointer).",
        "properties": {
          "method": {"enum": ["hill_climb", "lbfgsb"], "default": "hill_climb", "description": "hill_climb: the paper's Algorithm 1. lbfgsb: L-BFGS-B (LBFGSpp) on the exact gradient of the discretised J, bounds from the control set (incentive [-u_max, u_max], propaganda none, awareness u >= 0), in any coordinates."},
          "iterations": {"type": "integer", "minimum": 0, "maximum": 100000, "default": 40},
          "dt": {"type": "number", "default": 0.01},
          "alpha": {"type": "number", "default": 0.5, "description": "hill_climb's Armijo parameter."},
          "beta": {"type": "number", "default": 0.5, "description": "hill_climb's step factor."},
          "max_backtracks": {"type": "integer", "default": 50, "description": "hill_climb only."},
          "theta_tolerance": {"type": "number", "minimum": 0, "default": 0, "description": "Stop (tolerance) when |Theta| falls to it; both methods."},
          "coordinates": {"enum": ["auto", "plain", "logit"], "default": "auto"},
          "initial_guess": {"$ref": "#/components/schemas/InitialGuess"},
          "starts": {"type": "array", "minItems": 1, "maxItems": 1000, "items": {"$ref": "#/components/schemas/InitialGuess"}, "description": "Multi-start, in place of initial_guess (not both): each solved, the largest J returned (ties: lowest index), every start listed in the result's starts."},
          "threads": {"type": "integer", "minimum": 0, "maximum": 256, "default": 0, "description": "Starts solved at once; 0: one per hardware thread. The result does not depend on it."},
          "lbfgsb": {
            "type": "object",
            "description": "lbfgsb only (accepted, and ignored, with hill_climb).",
            "properties": {
              "memory": {"type": "integer", "minimum": 1, "maximum": 100, "default": 10},
              "gradient_tolerance": {"type": "number", "minimum": 0, "default": 1e-8, "description": "Stop (tolerance) when gradient_norm falls to it."},
              "f_tolerance": {"type": "number", "minimum": 0, "default": 1e-13, "description": "Stop (tolerance) when an iteration raises J by at most this times max(1, |J|)."},
              "max_evaluations": {"type": "integer", "minimum": 1, "maximum": 1000000, "default": 5000, "description": "Forward passes (each with its gradient); running out stops with status iterations."}
            }
          }
        }
      },
      "StartOutcome": {
        "type": "object",
        "required": ["guess", "J", "theta", "gradient_norm", "status", "iterations"],
        "properties": {
          "guess": {"$ref": "#/components/schemas/InitialGuess"},
          "J": {"type": ["number", "null"]}, "theta": {"type": ["number", "null"]}, "gradient_norm": {"type": ["number", "null"]},
          "status": {"enum": ["iterations", "tolerance", "line_search_stalled", "cancelled", "breakdown", "time_limit"]},
          "iterations": {"type": "integer"}
        }
      },
      "SimulationSpec": {"type": "object", "description": "A simulation spec (SPEC section 5), or {\"preset\": name, \"overrides\": merge-patch}.", "additionalProperties": true},
      "RegimeRequest": {"type": "object", "description": "{\"game\": {...}}; a problem or simulation spec is accepted too.", "additionalProperties": true},
      "Iterate": {
        "type": "object",
        "description": "One iterate u_k, as in a result's history, an SSE iteration event and a job's progress.",
        "required": ["k", "J", "theta", "step", "backtracks"],
        "properties": {
          "k": {"type": "integer", "description": "The iterate's index, 0..K."},
          "J": {"type": "number"}, "theta": {"type": "number"},
          "step": {"type": ["number", "null"], "description": "beta^l taken from u_k; null on the last iterate."},
          "backtracks": {"type": ["integer", "null"], "description": "l of that step; null on the last iterate."}
        }
      },
      "Restart": {
        "type": "object",
        "description": "The iterates reported so far are abandoned and the solve starts again at k = 0 (coordinates auto falling back to logit). Consumers reset their progress on it.",
        "required": ["coordinates", "reason"],
        "properties": {"coordinates": {"enum": ["logit"]}, "reason": {"type": "string"}}
      },
      "Progress": {
        "type": "object",
        "required": ["iterations", "restarts", "iterate"],
        "properties": {
          "iterations": {"type": "integer", "description": "K requested (solver.iterations)."},
          "restarts": {"type": "integer", "description": "Restarts of the running (or, once finished, the last) solve; 0 or 1."},
          "iterate": {"oneOf": [{"type": "null"}, {"$ref": "#/components/schemas/Iterate"}], "description": "While running: the latest iterate (null until the first, and again right after a restart). Finished: the summary's last iterate, step and backtracks null."}
        }
      },
      "JobSummary": {
        "type": "object",
        "description": "A job whose solve has a solution (succeeded, or cancelled with its best control so far).",
        "required": ["J", "theta", "solver_status", "coordinates", "iterations", "iterations_done", "solve_ms", "warnings"],
        "properties": {
          "J": {"type": "number"}, "theta": {"type": "number"}, "gradient_norm": {"type": "number"},
          "solver_status": {"enum": ["iterations", "tolerance", "line_search_stalled", "cancelled", "breakdown", "time_limit"]},
          "convergence": {"$ref": "#/components/schemas/Convergence"},
          "coordinates": {"enum": ["plain", "logit"], "description": "What was integrated."},
          "iterations": {"type": "integer", "description": "K requested."},
          "iterations_done": {"type": "integer", "description": "The last iterate's k."},
          "solve_ms": {"type": "number"},
          "warnings": {"type": "array", "items": {"type": "string"}},
          "breakdown": {"type": "string", "description": "solver_status breakdown only: what broke down after the last sound iterate."}
        }
      },
      "Convergence": {"enum": ["converged", "not_converged", "undetermined"], "description": "The core's verdict on a finished solve (judged once, in the core; front ends show it). Status tolerance: converged. Cancelled, breakdown or no iterate: undetermined. Stopped by the iteration (or lbfgsb evaluation) budget or a stalled line search: not_converged when the last |theta| is above 1e-6 and above a hundredth of the largest |theta| of the run, or, for method lbfgsb, when gradient_norm is above 1e-3; otherwise converged. A summary stored before the verdict existed reads undetermined; a result is judged on read."},
      "JobError": {
        "type": "object",
        "description": "Why a job failed.",
        "required": ["type", "detail"],
        "properties": {
          "type": {"enum": ["invalid-spec", "breakdown", "invalid-stored-spec", "timeout", "solver-error", "lost"], "description": "breakdown: a numerical breakdown at u_0, so no iterate to report; timeout: stopped at --job-timeout, with its best control so far as summary and result; lost: the server (or the PostgreSQL node) running it stopped during each of its --max-attempts runs: killed, crashed or restarted."},
          "detail": {"type": "string"},
          "errors": {"type": "array", "items": {"$ref": "#/components/schemas/FieldError"}}
        }
      },
      "Job": {
        "type": "object",
        "required": ["id", "status", "problem", "created_at", "progress"],
        "properties": {
          "id": {"type": "string"},
          "status": {"enum": ["queued", "running", "succeeded", "failed", "cancelled"]},
          "problem": {"enum": ["incentive", "propaganda", "awareness"]},
          "created_at": {"type": "string", "format": "date-time"},
          "started_at": {"type": ["string", "null"], "format": "date-time"},
          "finished_at": {"type": ["string", "null"], "format": "date-time"},
          "attempts": {"type": "integer", "description": "Times a worker started the job; more than 1 after a server restart."},
          "progress": {"$ref": "#/components/schemas/Progress"},
          "summary": {"$ref": "#/components/schemas/JobSummary"},
          "error": {"$ref": "#/components/schemas/JobError"},
          "cancel_requested": {"type": "boolean"},
          "links": {"type": "object"}
        }
      },
      "JobList": {"type": "object", "properties": {"jobs": {"type": "array", "items": {"$ref": "#/components/schemas/Job"}}, "next_cursor": {"type": ["string", "null"]}}},
      "SolveResult": {"type": "object", "description": "SPEC section 5: J, theta, gradient_norm (max-norm of the projected exact gradient per unit time, comparable with dH/du; 0 at a KKT point), coordinates, status, convergence and convergence_reason (the core's verdict and why, see the Convergence schema), iterations_done, history (Iterate items), trajectory (with u and lambda), after, switching_times, stats (forward_passes, backward_passes, gradient_passes, solve_ms), warnings, breakdown; starts (StartOutcome items) for a multi-start solve.", "properties": {"gradient_norm": {"type": ["number", "null"]}, "convergence": {"$ref": "#/components/schemas/Convergence"}, "convergence_reason": {"type": "string", "description": "One line: the verdict and the figures it rests on, for a page to show."}, "starts": {"type": "array", "items": {"$ref": "#/components/schemas/StartOutcome"}}}},
      "Preset": {"type": "object", "properties": {"name": {"type": "string"}, "kind": {"enum": ["solve", "simulate"]}, "description": {"type": "string"}, "published_J": {"type": ["number", "null"]}, "published_theta": {"type": ["number", "null"]}, "paper_seconds": {"type": ["number", "null"]}, "spec": {"type": "object"}}}
    },
    "responses": {
      "Error": {"description": "Problem details", "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}
    }
  },
  "paths": {
    "/jobs": {
      "post": {
        "operationId": "submitJob",
        "summary": "Validate, store durably and enqueue a solve.",
        "parameters": [{"name": "Idempotency-Key", "in": "header", "schema": {"type": "string", "maxLength": 255}, "description": "Same key and body: the same job again; same key, other body: 422."}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ProblemSpec"}}}},
        "responses": {
          "202": {"description": "Accepted and stored; Location names the job.", "headers": {"Location": {"schema": {"type": "string"}}}, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}},
          "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"},
          "411": {"$ref": "#/components/responses/Error"},
          "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"},
          "422": {"$ref": "#/components/responses/Error"},
          "503": {"description": "Queue full or shutting down; see Retry-After.", "headers": {"Retry-After": {"schema": {"type": "integer"}}}, "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}
        }
      },
      "get": {
        "operationId": "listJobs",
        "summary": "Jobs, newest first.",
        "parameters": [
          {"name": "status", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated statuses to keep."},
          {"name": "limit", "in": "query", "schema": {"type": "integer", "minimum": 1, "maximum": 1000, "default": 50}},
          {"name": "cursor", "in": "query", "schema": {"type": "string"}, "description": "next_cursor of the previous page."}
        ],
        "responses": {"200": {"description": "A page of jobs", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/JobList"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/jobs/{id}": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJob",
        "summary": "Status and progress; Retry-After while queued or running.",
        "responses": {"200": {"description": "The job", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      },
      "delete": {
        "operationId": "deleteJob",
        "summary": "Cancel a queued job (200) or a running one within an iteration (202); delete a finished one (204).",
        "responses": {
          "200": {"description": "Was queued; now cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}},
          "202": {"description": "Running; cancel requested", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Job"}}}},
          "204": {"description": "Finished job deleted"},
          "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}
        }
      }
    },
    "/jobs/{id}/result": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJobResult",
        "summary": "The full result of a finished job.",
        "parameters": [
          {"name": "fields", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated top-level members to keep (J, theta, status always stay), e.g. fields=trajectory."},
          {"name": "exclude", "in": "query", "schema": {"type": "string"}, "description": "Comma-separated members to drop; dots reach inside, e.g. exclude=history,trajectory.lambda."}
        ],
        "responses": {
          "200": {"description": "SPEC section 5 result", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SolveResult"}}}},
          "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"},
          "409": {"$ref": "#/components/responses/Error"}
        }
      }
    },
    "/jobs/{id}/spec": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "getJobSpec",
        "summary": "The job's problem spec as solved, every default filled in.",
        "responses": {
          "200": {"description": "SPEC section 5 problem spec", "content": {"application/json": {"schema": {"type": "object"}}}},
          "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}
        }
      }
    },
    "/jobs/{id}/events": {
      "parameters": [{"$ref": "#/components/parameters/JobId"}],
      "get": {
        "operationId": "jobEvents",
        "summary": "Server-Sent Events, SSE id = the job's event sequence number (only grows). 'status' (a Job: first, when the job starts running, and in place of events a slow client missed), 'iteration' (an Iterate), 'restart' (a Restart, before the new attempt's first iteration: reset on it), then 'done' (the final Job), or 'deleted' / 'shutdown'.",
        "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps": {
      "post": {
        "operationId": "submitSweep",
        "summary": "Submit a parameter sweep (docs/sweeps.md): every point is built and validated first (422 names the axis value, e.g. /axes/1/values/3); stored once; its points run on the job workers, which take a queued job before the next point. Idempotency-Key as for jobs.",
        "parameters": [{"name": "Idempotency-Key", "in": "header", "required": false, "schema": {"type": "string", "maxLength": 255}}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"type": "object", "required": ["base", "axes"], "properties": {"base": {"type": "object"}, "axes": {"type": "array"}, "mode": {"enum": ["grid", "zip"]}, "keep": {"enum": ["summary", "full"]}}}}}},
        "responses": {"202": {"description": "Accepted; Location names the sweep", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}}
      },
      "get": {
        "operationId": "listSweeps",
        "summary": "Sweeps, newest first: {sweeps: [Sweep], next_cursor}. ?status=queued,running filters; ?limit= 1-1000 (50); ?cursor= the next_cursor of the page before. Finished sweeps fall under retention as jobs do.",
        "responses": {"200": {"description": "Sweeps", "content": {"application/json": {"schema": {"type": "object"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps/{id}": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "getSweep",
        "summary": "A sweep's status, counts of points by status, progress, ETA and links.",
        "responses": {"200": {"description": "Sweep", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      },
      "delete": {
        "operationId": "deleteSweep",
        "summary": "Unfinished: cancels the points not yet started (running ones finish and are kept), 200 + Sweep. Finished: deletes it and its points, 204.",
        "responses": {"200": {"description": "Cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Sweep"}}}}, "204": {"description": "Deleted"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps/{id}/points": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "sweepPoints",
        "summary": "The finished points so far, in index order: {columns: {index: [...], <axis path>: [...], status, J, theta, ...}}. ?format=csv or Accept: text/csv for CSV with a header row; ?columns=index,J chooses.",
        "parameters": [{"name": "format", "in": "query", "schema": {"enum": ["json", "csv"]}}, {"name": "columns", "in": "query", "schema": {"type": "string"}}],
        "responses": {"200": {"description": "The table", "content": {"application/json": {"schema": {"type": "object"}}, "text/csv": {"schema": {"type": "string"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps/{id}/points/{index}": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}, {"$ref": "#/components/parameters/PointIndex"}],
      "get": {
        "operationId": "sweepPoint",
        "summary": "One point: {index, status, spec, summary (its table row, null until finished), links.result}.",
        "responses": {"200": {"description": "The point", "content": {"application/json": {"schema": {"type": "object"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps/{id}/points/{index}/result": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}, {"$ref": "#/components/parameters/PointIndex"}],
      "get": {
        "operationId": "sweepPointResult",
        "summary": "The point's full result (SPEC section 5): stored with keep = full, otherwise solved again from its spec (a solve is deterministic: the same numbers). 409 until it has succeeded.",
        "responses": {"200": {"description": "Result", "content": {"application/json": {"schema": {"type": "object"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}, "409": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/sweeps/{id}/events": {
      "parameters": [{"$ref": "#/components/parameters/SweepId"}],
      "get": {
        "operationId": "sweepEvents",
        "summary": "Server-Sent Events: 'progress' (a Sweep, at most every 250 ms and only when it changed), then 'done' (the final Sweep) or 'deleted'.",
        "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/simulate": {
      "post": {
        "operationId": "simulate",
        "summary": "Uncontrolled or fixed-control dynamics, at most 100000 steps.",
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SimulationSpec"}}}},
        "responses": {"200": {"description": "trajectory and regime", "content": {"application/json": {"schema": {"type": "object"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/regime": {
      "post": {
        "operationId": "regime",
        "summary": "Classify a game (SPEC section 4).",
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/RegimeRequest"}}}},
        "responses": {"200": {"description": "label, outcome, fixed points", "content": {"application/json": {"schema": {"type": "object"}}}}, "400": {"$ref": "#/components/responses/Error"}, "401": {"$ref": "#/components/responses/Error"}, "413": {"$ref": "#/components/responses/Error"}, "415": {"$ref": "#/components/responses/Error"}, "422": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/defaults": {
      "get": {
        "operationId": "getDefaults",
        "summary": "Every default of a problem or simulation spec, per problem and model, and the pointers that have none (required).",
        "responses": {"200": {"description": "defaults", "content": {"application/json": {"schema": {"type": "object", "properties": {"problems": {"type": "object"}, "simulations": {"type": "object"}, "required": {"type": "array", "items": {"type": "string"}}}}}}}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/presets": {
      "get": {
        "operationId": "listPresets",
        "summary": "The paper's examples (without their specs).",
        "responses": {"200": {"description": "presets", "content": {"application/json": {"schema": {"type": "object", "properties": {"presets": {"type": "array", "items": {"$ref": "#/components/schemas/Preset"}}}}}}}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/presets/{name}": {
      "parameters": [{"$ref": "#/components/parameters/PresetName"}],
      "get": {
        "operationId": "getPreset",
        "summary": "One preset with its spec.",
        "responses": {"200": {"description": "preset", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Preset"}}}}, "401": {"$ref": "#/components/responses/Error"}, "404": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/health": {
      "get": {
        "operationId": "health",
        "summary": "Liveness and store check, and this node (id, role, workers); never needs the token.",
        "security": [{}],
        "responses": {"200": {"description": "ok", "content": {"application/json": {"schema": {"type": "object"}}}}, "503": {"description": "store unavailable", "content": {"application/json": {"schema": {"type": "object"}}}}}
      }
    },
    "/metrics": {
      "get": {
        "operationId": "metrics",
        "summary": "Prometheus text: queue depth, running, totals by outcome, solve-time histogram.",
        "responses": {"200": {"description": "metrics", "content": {"text/plain": {"schema": {"type": "string"}}}}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/nodes": {
      "get": {
        "operationId": "listNodes",
        "summary": "The live nodes on this server's PostgreSQL database (a heartbeat within their lease): id, role, workers, running jobs, started and last heartbeat (ms since the epoch). Without --database-url: this node alone.",
        "responses": {"200": {"description": "nodes", "content": {"application/json": {"schema": {"type": "object", "required": ["nodes"], "properties": {"nodes": {"type": "array", "items": {"type": "object", "required": ["id", "role", "workers"], "properties": {"id": {"type": "string"}, "role": {"enum": ["all", "api", "worker"]}, "workers": {"type": "integer"}, "running": {"type": "integer"}, "lease_seconds": {"type": "number"}, "started_ms": {"type": "integer"}, "heartbeat_ms": {"type": "integer"}, "self": {"type": "boolean"}}}}}}}}}, "401": {"$ref": "#/components/responses/Error"}}
      }
    },
    "/openapi.json": {
      "get": {
        "operationId": "openapi",
        "summary": "This document.",
        "responses": {"200": {"description": "OpenAPI 3.1", "content": {"application/json": {"schema": {"type": "object"}}}}, "401": {"$ref": "#/components/responses/Error"}}
      }
    }
  }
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

}  // namespace

const std::string& openapi_document() {
  // Parsed once so that a typo above fails loudly at first use, and served compact.
  static const std::string doc = [] {
    auto d = nlohmann::json::parse(kDocument);
    d["servers"] = {{{"url", std::string(kApiPrefix)}}};
    add_protocol_answers(d);
    return d.dump();
  }();
  return doc;
}

}  // namespace otoc::server
