openapi: 3.1.0
info:
  title: skycover planner service
  version: 0.1.0
  description: |
    Coverage planning for UAV swarms over a Gaussian-RBF interest field (units and conventions:
    docs/model.md — metres, seconds, headings in radians counter-clockwise from east).
    Every error body is `{"error": {"code", "message", "field"?}}`. Requests beyond the
    service's in-flight limit are shed with 503 `overloaded` and a `Retry-After` header;
    requests that run past the request timeout get 503 `timeout`. Requests hyper cannot parse
    get JSON errors too: 400 `bad_request`, 414 `uri_too_long`, 431 `headers_too_large`.

    API versions: a route's path names the version of its request and response bodies. A
    change that would break a client gets a new version of the route; the old one keeps
    working, is marked `deprecated` here, and answers with a `Deprecation` header (RFC 9745)
    and a `Link` to its successor (`rel="successor-version"`). `POST /v2/evaluate` replaces
    `POST /v1/evaluate` (deprecated since 2026-12-14): same body, with `metrics` shaped as in
    `POST /v1/plan`. Every other route is at `/v1`.
security:
  - bearer: []
servers:
  - url: http://127.0.0.1:8080
tags:
  - name: Planning
    description: Commands for a swarm each control period, and the score of a period.
  - name: Swarms
    description: What the service remembers of each swarm_id, for dashboards.
  - name: Scenarios
    description: The loaded scenarios, their fields and their starts.
  - name: Navigation
    description: Transit through a city to a station.
  - name: Landing
    description: Landing on a moving ground vehicle.
  - name: Operations
    description: Probes, metrics, the dashboard and this documentation.
  - name: Deprecated
    description: Routes kept for old clients, each with its successor.
paths:
  /v1/plan:
    post:
      tags: [Planning]
      operationId: plan
      security:
        - bearer: [plan]
      summary: Commands for the next control period, and how the predicted positions score.
      description: |
        One command per UAV in request order, finite, speed in [0, v_max], heading in
        [0, 2 pi), valid for `valid_for_s` (one control period, tau): a UAV whose last command
        is older should hold position. With `swarm_id`, the call is recorded in that swarm's
        history, and a UAV of the swarm's previous call that is absent now is listed in
        `missing` and planned around at the position its last command took it to (no command
        is returned for it; forgotten after 10 calls in a row). Tolerances: a position up to one
        period of flight (tau v_max, 20 m at the defaults) outside the area is clamped onto its
        edge, and a sensed value down to -0.1 M delta_max (a tenth of the largest value a period
        can give) is read as 0; each such value is listed in `warnings`. Beyond them, and for
        NaN, infinity or a wrong type, the answer is 422 `invalid_value` naming the field.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/PlanRequest' }
            examples:
              convex_three_uavs:
                summary: "Three UAVs of paper-n20 near its hub, convex planner, recorded as swarm my-swarm"
                value: {
                    "swarm_id": "my-swarm",
                    "scenario": "paper-n20",
                    "planner": "convex",
                    "uavs": [
                      {
                        "id": "u0",
                        "x": 500,
                        "y": 500
                      },
                      {
                        "id": "u1",
                        "x": 510,
                        "y": 500
                      },
                      {
                        "id": "u2",
                        "x": 495,
                        "y": 508.66
                      }
                    ]
                  }
              unknown_planner:
                summary: "A planner that is not loaded (422 unknown_planner)"
                value: {
                    "scenario": "paper-n20",
                    "planner": "nope",
                    "uavs": [
                      {
                        "id": "u0",
                        "x": 500,
                        "y": 500
                      }
                    ]
                  }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The plan.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/PlanResponse' }
              examples:
                convex_three_uavs:
                  summary: "The plan"
                  value: {
                      "commands": [
                        {
                          "id": "u0",
                          "speed": 0.0,
                          "heading": 0.0
                        },
                        {
                          "id": "u1",
                          "speed": 20.0,
                          "heading": 5.25998
                        },
                        {
                          "id": "u2",
                          "speed": 20.0,
                          "heading": 2.51205
                        }
                      ],
                      "planner": "convex",
                      "metrics": {
                        "scenario": "paper-n20",
                        "terms": {
                          "interest": 4.12482,
                          "spread": 0.0,
                          "connected": 3.0,
                          "energy_j": 320.0,
                          "collisions": 0.0,
                          "coverage_connected": 0.0358491
                        },
                        "reward_mode": "paper",
                        "reward": 6.80482,
                        "coverage": {
                          "coverage_interest": 0.0358491,
                          "coverage_area": 0.0294,
                          "connected_fraction": 1.0,
                          "lloyd_cost": 48468500000.0,
                          "energy_j": 320.0,
                          "collisions": 0.0
                        }
                      },
                      "elapsed_ms": 0.501668,
                      "timing": { "queued_ms": 0.021, "prepare_ms": 0.0, "plan_ms": 0.501668 },
                      "valid_for_s": 1.0,
                      "link_margin_m": 10.0,
                      "warnings": [
                        {
                          "id": "",
                          "field": "uavs",
                          "reported": 3.0,
                          "used": 3.0,
                          "message": "scenario \"paper-n20\" is made for 20 UAVs (its uav_count); this swarm has 3: planned for the 3 as they are"
                        }
                      ],
                      "recovering": [],
                      "missing": [],
                      "no_fly": [],
                      "track": {
                        "measurement_sd_m": 3.0,
                        "uavs": [
                          {"id": "u0", "x": 500.0, "y": 500.0, "sd_m": 3.0, "report": "started"},
                          {"id": "u1", "x": 510.0, "y": 500.0, "sd_m": 3.0, "report": "started"},
                          {"id": "u2", "x": 495.0, "y": 508.66, "sd_m": 3.0, "report": "started"}
                        ]
                      }
                    }
        '400': { $ref: '#/components/responses/BadRequest' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v2/evaluate:
    post:
      tags: [Planning]
      operationId: evaluate_v2
      security:
        - bearer: [plan]
      summary: Apply one control period to a swarm; positions after it, scored like a plan.
      description: |
        The swarm after one control period of the given commands (every UAV hovers when
        `commands` is absent), and how those positions score: `metrics` is the object
        `POST /v1/plan` answers (`scenario`, `terms`, `reward_mode`, `reward`, `coverage`), so
        one parser reads both. The body is the one of `/v1/evaluate`. Reports beyond the
        tolerances of `POST /v1/plan` are refused with 422 naming the field; values accepted
        after clamping are listed in `warnings` (an empty list when none).
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/EvaluateRequestV2' }
            examples:
              one_period:
                summary: "api/examples/evaluate.json (a swarm of paper-n20 cut to three UAVs, two of them moving), the scenario named"
                value: {
                    "scenario": "paper-n20",
                    "uavs": [
                      {
                        "id": "u0",
                        "x": 500,
                        "y": 500
                      },
                      {
                        "id": "u1",
                        "x": 510,
                        "y": 500
                      },
                      {
                        "id": "u2",
                        "x": 495,
                        "y": 508.66
                      }
                    ],
                    "commands": [
                      {
                        "id": "u0",
                        "speed": 0,
                        "heading": 0
                      },
                      {
                        "id": "u1",
                        "speed": 20,
                        "heading": 0
                      },
                      {
                        "id": "u2",
                        "speed": 15,
                        "heading": 2.0944
                      }
                    ]
                  }
              clamped_report:
                summary: "Two hovering UAVs, one reported 5 m west of the area (clamped onto its edge)"
                value: {
                    "scenario": "paper-n20",
                    "uavs": [
                      {
                        "id": "u0",
                        "x": 500,
                        "y": 500
                      },
                      {
                        "id": "u1",
                        "x": -5,
                        "y": 500
                      }
                    ]
                  }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The swarm after the period, and how it scores.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/EvaluateV2Response' }
              examples:
                one_period:
                  summary: "The swarm after the period"
                  value: {
                      "uavs": [
                        {
                          "id": "u0",
                          "x": 500.0,
                          "y": 500.0,
                          "sensed": 1.36779,
                          "connected": true,
                          "hops": 0,
                          "path_m": 0.0,
                          "in_no_fly_zone": false
                        },
                        {
                          "id": "u1",
                          "x": 530.0,
                          "y": 500.0,
                          "sensed": 1.35867,
                          "connected": true,
                          "hops": 1,
                          "path_m": 30.0,
                          "in_no_fly_zone": false
                        },
                        {
                          "id": "u2",
                          "x": 487.5,
                          "y": 521.65,
                          "sensed": 1.16404,
                          "connected": true,
                          "hops": 1,
                          "path_m": 24.9998,
                          "in_no_fly_zone": false
                        }
                      ],
                      "metrics": {
                        "scenario": "paper-n20",
                        "terms": {
                          "interest": 3.8905,
                          "spread": 0.0,
                          "connected": 3.0,
                          "energy_j": 280.0,
                          "collisions": 0.0,
                          "coverage_connected": 0.031502
                        },
                        "reward_mode": "paper",
                        "reward": 6.6105,
                        "coverage": {
                          "coverage_interest": 0.031502,
                          "coverage_area": 0.029,
                          "connected_fraction": 1.0,
                          "lloyd_cost": 49742000000.0,
                          "energy_j": 280.0,
                          "collisions": 0.0
                        }
                      },
                      "warnings": []
                    }
                clamped_report:
                  summary: "The clamped position, listed in warnings"
                  value: {
                      "uavs": [
                        {
                          "id": "u0",
                          "x": 500.0,
                          "y": 500.0,
                          "sensed": 1.36779,
                          "connected": true,
                          "hops": 0,
                          "path_m": 0.0,
                          "in_no_fly_zone": false
                        },
                        {
                          "id": "u1",
                          "x": 0.0,
                          "y": 500.0,
                          "sensed": 0.316696,
                          "connected": false,
                          "hops": null,
                          "path_m": null,
                          "in_no_fly_zone": false
                        }
                      ],
                      "metrics": {
                        "scenario": "paper-n20",
                        "terms": {
                          "interest": 1.68449,
                          "spread": 722.872,
                          "connected": 1.0,
                          "energy_j": 0.0,
                          "collisions": 0.0,
                          "coverage_connected": 0.0233715
                        },
                        "reward_mode": "paper",
                        "reward": 3.40736,
                        "coverage": {
                          "coverage_interest": 0.0272056,
                          "coverage_area": 0.0312,
                          "connected_fraction": 0.5,
                          "lloyd_cost": 38603000000.0,
                          "energy_j": 0.0,
                          "collisions": 0.0
                        }
                      },
                      "warnings": [
                        {
                          "id": "u1",
                          "field": "uavs[1].x",
                          "reported": -5.0,
                          "used": 0.0,
                          "message": "x = -5 lies 5.000 m outside the area (within the 20 m tolerance): planned at x = 0"
                        }
                      ]
                    }
        '400': { $ref: '#/components/responses/BadRequest' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/evaluate:
    post:
      tags: [Deprecated]
      operationId: evaluate
      deprecated: true
      security:
        - bearer: [plan]
      summary: "Deprecated: use POST /v2/evaluate. One control period, scored in the v1 shape."
      description: |
        **Deprecated since 2026-12-14; use `POST /v2/evaluate`**, which takes the same body and
        answers the same numbers with `metrics` shaped as in `POST /v1/plan`
        (`{scenario, terms, reward_mode, reward, coverage}`). Here `scenario`, `terms`,
        `reward_mode` and `reward` are at the top level and `metrics` is the coverage object
        alone; `warnings` is absent when there are none. The route keeps working unchanged for
        the clients that read this shape. Every answer on it (errors included) carries
        `Deprecation: @1797206400` (RFC 9745: the date, in Unix seconds) and
        `Link: </v2/evaluate>; rel="successor-version", </docs#operation/evaluate>;
        rel="deprecation"; type="text/html"`.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/EvaluateRequest' }
            examples:
              one_period:
                summary: "api/examples/evaluate.json: three UAVs, two of them moving"
                value: {
                    "uavs": [
                      {
                        "id": "u0",
                        "x": 500,
                        "y": 500
                      },
                      {
                        "id": "u1",
                        "x": 510,
                        "y": 500
                      },
                      {
                        "id": "u2",
                        "x": 495,
                        "y": 508.66
                      }
                    ],
                    "commands": [
                      {
                        "id": "u0",
                        "speed": 0,
                        "heading": 0
                      },
                      {
                        "id": "u1",
                        "speed": 20,
                        "heading": 0
                      },
                      {
                        "id": "u2",
                        "speed": 15,
                        "heading": 2.0944
                      }
                    ]
                  }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The swarm after the period (v1 shape).
          headers:
            Deprecation: { $ref: '#/components/headers/Deprecation' }
            Link: { $ref: '#/components/headers/SuccessorLink' }
          content:
            application/json:
              schema: { $ref: '#/components/schemas/EvaluateResponse' }
              examples:
                one_period:
                  summary: "The swarm after the period"
                  value: {
                      "scenario": "paper-n20",
                      "uavs": [
                        {
                          "id": "u0",
                          "x": 500.0,
                          "y": 500.0,
                          "sensed": 1.36779,
                          "connected": true,
                          "hops": 0,
                          "path_m": 0.0,
                          "in_no_fly_zone": false
                        },
                        {
                          "id": "u1",
                          "x": 530.0,
                          "y": 500.0,
                          "sensed": 1.35867,
                          "connected": true,
                          "hops": 1,
                          "path_m": 30.0,
                          "in_no_fly_zone": false
                        },
                        {
                          "id": "u2",
                          "x": 487.5,
                          "y": 521.65,
                          "sensed": 1.16404,
                          "connected": true,
                          "hops": 1,
                          "path_m": 24.9998,
                          "in_no_fly_zone": false
                        }
                      ],
                      "terms": {
                        "interest": 3.8905,
                        "spread": 0.0,
                        "connected": 3.0,
                        "energy_j": 280.0,
                        "collisions": 0.0,
                        "coverage_connected": 0.031502
                      },
                      "reward_mode": "paper",
                      "reward": 6.6105,
                      "metrics": {
                        "coverage_interest": 0.031502,
                        "coverage_area": 0.029,
                        "connected_fraction": 1.0,
                        "lloyd_cost": 49742000000.0,
                        "energy_j": 280.0,
                        "collisions": 0.0
                      }
                    }
        '400': { $ref: '#/components/responses/BadRequest' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '408': { $ref: '#/components/responses/BodyTimeout' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/scenarios:
    get:
      tags: [Scenarios]
      operationId: listScenarios
      security:
        - bearer: [read]
      summary: The loaded scenarios.
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: Names, N and descriptions.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/ScenarioList' }
              examples:
                bundled:
                  summary: "The bundled scenarios"
                  value: {
                      "default": "paper-n20",
                      "scenarios": [
                        {
                          "name": "large-n200",
                          "n": 200,
                          "description": "Large swarm: N = 200 on 3 km x 3 km, 40 Gaussians, lattice start (40 m spacing)"
                        },
                        {
                          "name": "paper-n15",
                          "n": 15,
                          "description": "Paper scenario (docs/model.md defaults), N = 15"
                        },
                        {
                          "name": "paper-n20",
                          "n": 20,
                          "description": "Paper scenario (docs/model.md defaults), N = 20; the embedded default"
                        },
                        {
                          "name": "urban-nofly-n20",
                          "n": 20,
                          "description": "Paper parameters with 8 circular no-fly zones (urban obstacles), N = 20"
                        }
                      ]
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/scenarios/{name}:
    get:
      tags: [Scenarios]
      operationId: getScenario
      security:
        - bearer: [read]
      summary: One scenario with every default filled in (a valid scenario file).
      parameters:
        - { name: name, in: path, required: true, schema: { type: string }, examples: { paper_n15: { value: "paper-n15" }, unknown_scenario: { value: "nope" } } }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The resolved scenario.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/ScenarioFile' }
              examples:
                paper_n15:
                  summary: "paper-n15 with every default filled in"
                  value: {
                      "name": "paper-n15",
                      "description": "Paper scenario (docs/model.md defaults), N = 15",
                      "area": {
                        "width": 1000.0,
                        "height": 1000.0
                      },
                      "uav_count": 15,
                      "sink": 0,
                      "sink_moves": false,
                      "hub": {
                        "x": 500.0,
                        "y": 500.0
                      },
                      "start": {
                        "positions": [
                          {
                            "x": 500.0,
                            "y": 500.0
                          },
                          {
                            "x": 510.0,
                            "y": 500.0
                          },
                          {
                            "x": 509.01,
                            "y": 504.339
                          },
                          {
                            "x": 506.235,
                            "y": 507.818
                          },
                          {
                            "x": 502.225,
                            "y": 509.749
                          },
                          {
                            "x": 497.775,
                            "y": 509.749
                          },
                          {
                            "x": 493.765,
                            "y": 507.818
                          },
                          {
                            "x": 490.99,
                            "y": 504.339
                          },
                          {
                            "x": 490.0,
                            "y": 500.0
                          },
                          {
                            "x": 490.99,
                            "y": 495.661
                          },
                          {
                            "x": 493.765,
                            "y": 492.182
                          },
                          {
                            "x": 497.775,
                            "y": 490.251
                          },
                          {
                            "x": 502.225,
                            "y": 490.251
                          },
                          {
                            "x": 506.235,
                            "y": 492.182
                          },
                          {
                            "x": 509.01,
                            "y": 495.661
                          }
                        ]
                      },
                      "r_s": 80.0,
                      "r_c": 160.0,
                      "link_margin": 10.0,
                      "report_smoothing": 0.0,
                      "adaptive_margin": 4.0,
                      "e0": 8.0,
                      "tau": 1.0,
                      "v_max": 20.0,
                      "f": 4.0,
                      "episode_length": 200,
                      "field": [
                        {
                          "x": 157.8,
                          "y": 167.99,
                          "sigma": 120.43,
                          "beta": 0.863
                        },
                        {
                          "x": 601.26,
                          "y": 359.36,
                          "sigma": 58.31,
                          "beta": 0.925
                        },
                        {
                          "x": 364.46,
                          "y": 989.97,
                          "sigma": 70.02,
                          "beta": 0.692
                        },
                        {
                          "x": 521.25,
                          "y": 257.31,
                          "sigma": 92.66,
                          "beta": 0.763
                        },
                        {
                          "x": 302.97,
                          "y": 75.77,
                          "sigma": 82.29,
                          "beta": 0.609
                        },
                        {
                          "x": 438.23,
                          "y": 819.74,
                          "sigma": 52.35,
                          "beta": 0.538
                        },
                        {
                          "x": 278.65,
                          "y": 481.9,
                          "sigma": 138.61,
                          "beta": 0.539
                        },
                        {
                          "x": 145.3,
                          "y": 977.11,
                          "sigma": 120.34,
                          "beta": 0.714
                        },
                        {
                          "x": 573.32,
                          "y": 339.14,
                          "sigma": 99.63,
                          "beta": 0.758
                        },
                        {
                          "x": 227.75,
                          "y": 38.5,
                          "sigma": 110.66,
                          "beta": 0.721
                        }
                      ],
                      "no_fly_zones": [],
                      "reward": {
                        "mode": "paper",
                        "w_interest": 1.0,
                        "w_spread": 0.001,
                        "w_connect": 1.0,
                        "w_energy": 0.001,
                        "w_collision": 10.0
                      },
                      "metrics": {
                        "cell": 10.0
                      },
                      "seed": 7
                    }
        '404': { $ref: '#/components/responses/NotFound' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/planners:
    get:
      tags: [Planning]
      operationId: listPlanners
      security:
        - bearer: [read]
      summary: The loaded planners; each fixed-N policy with its N.
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: Planners by name.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/PlannerList' }
              examples:
                bundled:
                  summary: "What a plain `skycover serve` loads"
                  value: {
                      "planners": [
                        {
                          "name": "convex",
                          "description": "receding-horizon second-order cone program (clarabel): interest, coverage and spreading against energy, connectivity kept by cones on a spanning tree; hovers when a solve fails"
                        },
                        {
                          "name": "convex-disc",
                          "description": "convex led by the coverage metric itself (a smoothed disc-coverage gain and the Lloyd cost): at or above Lloyd's coverage on most fields with every UAV connected, at more energy than convex"
                        },
                        {
                          "name": "ddpg",
                          "description": "the general policy ddpg:general for any N and any scenario; fixed-N policies by name: ddpg:paper-n15 (N = 15), ddpg:paper-n20 (N = 20)"
                        },
                        {
                          "name": "ddpg:general",
                          "description": "general swarm policy: one network shared by every UAV, any N and any area, trained by imitation of convex on random fields (N 10..200), its moves projected onto convex's link bounds, then the connectivity shield; on a field it is not told, a second network trained on the swarm's belief"
                        },
                        {
                          "name": "ddpg:paper-n15",
                          "description": "DDPG policy trained on paper-n15 (500 episodes, coverage reward, flown through the connectivity shield)",
                          "n": 15
                        },
                        {
                          "name": "ddpg:paper-n20",
                          "description": "DDPG policy trained on paper-n20 (500 episodes, coverage reward, flown through the connectivity shield)",
                          "n": 20
                        },
                        {
                          "name": "hover",
                          "description": "every UAV hovers: the baseline that spends no energy"
                        },
                        {
                          "name": "lawnmower",
                          "description": "lawnmower survey (QGroundControl's survey pattern, the operators' default): one strip per UAV, flown as a boustrophedon loop with lanes at most the sensing diameter apart, strips by UAV id; ignores the field and connectivity"
                        },
                        {
                          "name": "lloyd",
                          "description": "Lloyd / centroidal-Voronoi coverage weighted by the interest field (Cortes et al. 2004); ignores connectivity"
                        }
                      ]
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/swarms:
    get:
      tags: [Swarms]
      operationId: listSwarms
      security:
        - bearer: [read]
      summary: The swarms with recorded plan calls, most recently used first.
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: Swarms and their last call.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/SwarmList' }
              examples:
                after_one_plan:
                  summary: "After the plan example (swarm my-swarm)"
                  value: {
                      "swarms": [
                        {
                          "swarm_id": "my-swarm",
                          "scenario": "paper-n20",
                          "calls": 1,
                          "last": {
                            "time_ms": 1797210343740,
                            "planner": "convex",
                            "coverage_interest": 0.0358491,
                            "connected_fraction": 1.0,
                            "energy_j": 320.0,
                            "reward": 6.80482
                          }
                        }
                      ],
                      "max_swarms": 1024,
                      "history_len": 512,
                      "evicted": 0
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/swarms/{id}/metrics:
    get:
      tags: [Swarms]
      operationId: swarmMetrics
      security:
        - bearer: [read]
      summary: A swarm's recent plan calls (bounded ring), last positions and commands.
      parameters:
        - { name: id, in: path, required: true, schema: { type: string }, examples: { my_swarm: { value: "my-swarm" } } }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The swarm's history.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/SwarmMetrics' }
              examples:
                my_swarm:
                  summary: "After the plan example"
                  value: {
                      "swarm_id": "my-swarm",
                      "scenario": "paper-n20",
                      "calls": 1,
                      "history": [
                        {
                          "time_ms": 1797210343740,
                          "planner": "convex",
                          "coverage_interest": 0.0358491,
                          "connected_fraction": 1.0,
                          "energy_j": 320.0,
                          "reward": 6.80482
                        }
                      ],
                      "last_positions": [
                        {
                          "id": "u0",
                          "x": 500.0,
                          "y": 500.0
                        },
                        {
                          "id": "u1",
                          "x": 510.0,
                          "y": 500.0
                        },
                        {
                          "id": "u2",
                          "x": 495.0,
                          "y": 508.66
                        }
                      ],
                      "last_commands": [
                        {
                          "id": "u0",
                          "speed": 0.0,
                          "heading": 0.0
                        },
                        {
                          "id": "u1",
                          "speed": 20.0,
                          "heading": 5.25998
                        },
                        {
                          "id": "u2",
                          "speed": 20.0,
                          "heading": 2.51205
                        }
                      ]
                    }
        '404': { $ref: '#/components/responses/NotFound' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/swarms/{id}/state:
    get:
      tags: [Swarms]
      operationId: swarmState
      security:
        - bearer: [read]
      summary: What a live map of a swarm draws - last positions and commands, connectivity, radio links.
      description: |
        The positions reported in the swarm's last plan call, the commands returned, whether
        each UAV reaches the sink over radio links (d_ij <= r_c) at those positions, the links
        themselves (at most 4096; `links_truncated` says when some were dropped), the
        scenario's radii, area, sink and no-fly zones, and the position tracks' estimates with
        their uncertainty.
      parameters:
        - { name: id, in: path, required: true, schema: { type: string }, examples: { my_swarm: { value: "my-swarm" } } }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The swarm's last state.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/SwarmStateView' }
              examples:
                my_swarm:
                  summary: "After the plan example"
                  value: {
                      "swarm_id": "my-swarm",
                      "scenario": "paper-n20",
                      "calls": 1,
                      "last": {
                        "time_ms": 1797210343740,
                        "planner": "convex",
                        "coverage_interest": 0.0358491,
                        "connected_fraction": 1.0,
                        "energy_j": 320.0,
                        "reward": 6.80482
                      },
                      "area": {
                        "width": 1000.0,
                        "height": 1000.0
                      },
                      "r_s": 80.0,
                      "r_c": 160.0,
                      "sink": 0,
                      "positions": [
                        {
                          "id": "u0",
                          "x": 500.0,
                          "y": 500.0
                        },
                        {
                          "id": "u1",
                          "x": 510.0,
                          "y": 500.0
                        },
                        {
                          "id": "u2",
                          "x": 495.0,
                          "y": 508.66
                        }
                      ],
                      "commands": [
                        {
                          "id": "u0",
                          "speed": 0.0,
                          "heading": 0.0
                        },
                        {
                          "id": "u1",
                          "speed": 20.0,
                          "heading": 5.25998
                        },
                        {
                          "id": "u2",
                          "speed": 20.0,
                          "heading": 2.51205
                        }
                      ],
                      "connected": [
                        true,
                        true,
                        true
                      ],
                      "links": [
                        [
                          0,
                          1
                        ],
                        [
                          0,
                          2
                        ],
                        [
                          1,
                          2
                        ]
                      ],
                      "links_truncated": false,
                      "no_fly_zones": [],
                      "tracks": [
                        { "id": "u0", "x": 500.0, "y": 500.0, "sd_m": 3.0 },
                        { "id": "u1", "x": 510.0, "y": 500.0, "sd_m": 3.0 },
                        { "id": "u2", "x": 495.0, "y": 508.66, "sd_m": 3.0 }
                      ]
                    }
        '404': { $ref: '#/components/responses/NotFound' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/swarms/{id}/field:
    get:
      tags: [Swarms]
      operationId: swarmField
      security:
        - bearer: [read]
      summary: What a swarm that was not told its field (field_knowledge sensed or prior) believes of it, on a grid of about 50 cells along the longer side.
      parameters:
        - { name: id, in: path, required: true, schema: { type: string }, examples: { my_swarm: { value: "my-swarm" } } }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The belief's mean and standard deviation.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/BeliefGrid' }
              examples:
                blind_swarm:
                  summary: "A swarm after two calls, shown on 2 x 2 cells (the service answers about 50 x 50)"
                  value: {
                      "swarm_id": "blind",
                      "scenario": "blind-n20",
                      "area": { "width": 1000.0, "height": 1000.0 },
                      "nx": 2, "ny": 2, "cell_w": 500.0, "cell_h": 500.0,
                      "mean": [0.0, 0.0, 0.0, 0.61],
                      "std": [0.88, 0.88, 0.88, 0.12],
                      "unexplored": [true, true, true, false],
                      "unexplored_share": 0.92,
                      "periods": 2,
                      "observations": 40
                    }
        '404':
          description: No plan call recorded for the swarm (`unknown_swarm`), or its scenario knows its field and it keeps no belief (`no_belief`).
          content:
            application/json:
              schema: { $ref: '#/components/schemas/ErrorBody' }
              examples:
                my_swarm:
                  summary: "The plan example's swarm plans in paper-n20, whose field is known"
                  value: {
                      "error": {
                        "code": "no_belief",
                        "message": "swarm_id \"my-swarm\" plans in a scenario whose field is known (field_knowledge \"known\"): it keeps no belief"
                      }
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/scenarios/{name}/start:
    get:
      tags: [Scenarios]
      operationId: scenarioStart
      security:
        - bearer: [read]
      summary: The scenario's start as the `uavs` of a first plan call.
      description: |
        One report per UAV at the scenario's start position, ids `u0`, `u1`, ... in the
        scenario's order, and the sink's id: post them as `uavs` to `POST /v1/plan` to fly the
        scenario from its start.
      parameters:
        - { name: name, in: path, required: true, schema: { type: string }, examples: { paper_n15: { value: "paper-n15" } } }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The start.
          content:
            application/json:
              schema:
                type: object
                additionalProperties: false
                required: [scenario, uavs, sink]
                properties:
                  scenario: { type: string }
                  uavs:
                    type: array
                    items: { $ref: '#/components/schemas/UavState' }
                  sink: { type: string, description: "The id of the sink UAV." }
              examples:
                paper_n15:
                  summary: "paper-n15's ring start"
                  value: {
                        "scenario": "paper-n15",
                        "uavs": [
                          {
                            "id": "u0",
                            "x": 500.0,
                            "y": 500.0
                          },
                          {
                            "id": "u1",
                            "x": 510.0,
                            "y": 500.0
                          },
                          {
                            "id": "u2",
                            "x": 509.0096886790242,
                            "y": 504.33883739117556
                          },
                          {
                            "id": "u3",
                            "x": 506.23489801858733,
                            "y": 507.8183148246803
                          },
                          {
                            "id": "u4",
                            "x": 502.22520933956315,
                            "y": 509.74927912181823
                          },
                          {
                            "id": "u5",
                            "x": 497.77479066043685,
                            "y": 509.74927912181823
                          },
                          {
                            "id": "u6",
                            "x": 493.76510198141267,
                            "y": 507.8183148246803
                          },
                          {
                            "id": "u7",
                            "x": 490.9903113209758,
                            "y": 504.33883739117556
                          },
                          {
                            "id": "u8",
                            "x": 490.0,
                            "y": 500.0
                          },
                          {
                            "id": "u9",
                            "x": 490.9903113209758,
                            "y": 495.66116260882444
                          },
                          {
                            "id": "u10",
                            "x": 493.76510198141267,
                            "y": 492.1816851753197
                          },
                          {
                            "id": "u11",
                            "x": 497.77479066043685,
                            "y": 490.25072087818177
                          },
                          {
                            "id": "u12",
                            "x": 502.22520933956315,
                            "y": 490.25072087818177
                          },
                          {
                            "id": "u13",
                            "x": 506.23489801858733,
                            "y": 492.1816851753197
                          },
                          {
                            "id": "u14",
                            "x": 509.0096886790242,
                            "y": 495.66116260882444
                          }
                        ],
                        "sink": "u0"
                      }
        '404': { $ref: '#/components/responses/NotFound' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
  /v1/scenarios/{name}/field:
    get:
      tags: [Scenarios]
      operationId: scenarioField
      security:
        - bearer: [read]
      summary: The interest field on a coarse grid (for heat maps).
      description: |
        delta (Eq. 1) at the centres of a grid of at most `cells` cells along the longer side
        of the area (the other side in proportion), row-major with y outer, row 0 at the
        southern edge.
      parameters:
        - { name: name, in: path, required: true, schema: { type: string }, examples: { paper_n20_4x4: { value: "paper-n20" } } }
        - name: cells
          examples: { paper_n20_4x4: { value: 4 } }
          in: query
          required: false
          description: Cells along the longer side, 1-200 (default 50); others get 422 `invalid_value`.
          schema: { type: integer, minimum: 1, maximum: 200, default: 50 }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The field grid.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/FieldGrid' }
              examples:
                paper_n20_4x4:
                  summary: "paper-n20 on 4 x 4 cells"
                  value: {
                      "scenario": "paper-n20",
                      "area": {
                        "width": 1000.0,
                        "height": 1000.0
                      },
                      "nx": 4,
                      "ny": 4,
                      "cell_w": 250.0,
                      "cell_h": 250.0,
                      "max": 1.6421,
                      "values": [
                        1.18517,
                        0.830523,
                        0.215505,
                        0.000958515,
                        0.411121,
                        0.553097,
                        1.6421,
                        0.00753952,
                        0.181486,
                        0.252211,
                        0.0249335,
                        0.000156642,
                        0.496856,
                        0.414497,
                        0.00131057,
                        9.33101e-07
                      ],
                      "no_fly_zones": [],
                      "hub": {
                        "x": 500.0,
                        "y": 500.0
                      }
                    }
        '404': { $ref: '#/components/responses/NotFound' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/land:
    post:
      tags: [Landing]
      operationId: land
      security:
        - bearer: [plan]
      summary: Velocity references for a UAV landing on its moving platform.
      description: |
        Give the UAV's state relative to its platform (`relative`, with `platform_velocity` for
        controllers that feed it forward), or both absolute states (`uav` and `platform`). The
        `ddpg` controller (default) is the bundled landing policy compiled into the binary; `pd`
        is the PD tracker with the platform's velocity fed forward (it needs the platform's
        velocity). The answer is the horizontal velocity reference (its norm capped at the
        UAV's largest) and the constant descent the controller was designed for.
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/LandRequest' }
            examples:
              relative_ddpg:
                summary: "The bundled DDPG controller, the state relative to the platform"
                value: {
                    "relative": {
                      "x": 1.2,
                      "y": -0.7,
                      "z": 2.5,
                      "vx": 0.3,
                      "vy": -0.1
                    },
                    "platform_velocity": {
                      "vx": 1.0,
                      "vy": 0.0
                    }
                  }
              absolute_pd:
                summary: "The PD baseline, both absolute states"
                value: {
                    "controller": "pd",
                    "uav": {
                      "x": 3.2,
                      "y": 4.3,
                      "z": 2.8,
                      "vx": 1.3,
                      "vy": -0.1
                    },
                    "platform": {
                      "x": 2.0,
                      "y": 5.0,
                      "z": 0.3,
                      "vx": 1.0,
                      "vy": 0.0
                    }
                  }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The velocity reference.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/LandResponse' }
              examples:
                relative_ddpg:
                  summary: "The DDPG controller's velocity reference"
                  value: {
                      "controller": "ddpg",
                      "vx": -0.92689,
                      "vy": 1.19248,
                      "vz": -0.3,
                      "relative": {
                        "x": 1.2,
                        "y": -0.7,
                        "z": 2.5,
                        "vx": 0.3,
                        "vy": -0.1
                      },
                      "touchdown": false
                    }
                absolute_pd:
                  summary: "The PD tracker's velocity reference"
                  value: {
                      "controller": "pd",
                      "vx": -0.5,
                      "vy": 0.86,
                      "vz": -0.3,
                      "relative": {
                        "x": 1.2,
                        "y": -0.7,
                        "z": 2.5,
                        "vx": 0.3,
                        "vy": -0.1
                      },
                      "touchdown": false
                    }
        '400': { $ref: '#/components/responses/BadRequest' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /:
    get:
      tags: [Operations]
      operationId: dashboard
      security: []
      summary: The live dashboard (HTML; its script and style are inlined, no external requests).
      description: |
        Lists the swarms and draws the selected one (default the most recent; `#swarm=ID` in the
        URL selects one) over the scenario's field, with charts of its recent plan calls,
        refreshing every second. It reads only the JSON endpoints above.
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /metrics:
    get:
      tags: [Operations]
      operationId: metrics
      security:
        - bearer: [read]
      summary: Prometheus metrics (text exposition format 0.0.4).
      description: |
        Request counts and latency histograms by method, matched route and status; planning
        time and fallbacks by planner; requests in flight; UAVs missing from plan calls
        (`skycover_missing_uavs_total`, and `skycover_swarm_missing_uavs` per swarm), UAVs being
        recovered and input warnings; per-swarm gauges for the 32 most recently used swarms
        only.
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /healthz:
    get:
      tags: [Operations]
      operationId: healthz
      security: []
      summary: The process is alive.
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Health' }
              examples:
                alive:
                  summary: "Alive"
                  value: {
                      "status": "ok"
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /readyz:
    get:
      tags: [Operations]
      operationId: readyz
      security: []
      summary: Scenarios and policies are loaded (503 `not_ready` until then); the body reports the swarm store's state.
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/Health' }
              examples:
                ready:
                  summary: "Scenarios and policies are loaded"
                  value: {
                      "status": "ready",
                      "swarm_store": { "backend": "memory", "state": "up" }
                    }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /openapi.yaml:
    get:
      tags: [Operations]
      operationId: openapi
      security: []
      summary: This document.
      responses:
        '200':
          description: The OpenAPI document.
          content:
            application/yaml:
              schema: { type: object }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /openapi.json:
    get:
      tags: [Operations]
      operationId: openapiJson
      security: []
      summary: This document, as JSON (the same document as /openapi.yaml).
      responses:
        '200':
          description: The OpenAPI document.
          content:
            application/json:
              schema: { type: object, required: [openapi, info, paths] }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /docs:
    get:
      tags: [Operations]
      operationId: docs
      security: []
      summary: This document as a browsable page (Redoc, served by the service itself; works offline).
      responses:
        '200':
          description: The page; it loads /docs/redoc.standalone.js and /openapi.json.
          content:
            text/html:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /docs/redoc.standalone.js:
    get:
      tags: [Operations]
      operationId: docsScript
      security: []
      summary: Redoc 2.5.4's standalone bundle (MIT), the script of /docs.
      responses:
        '200':
          description: The script.
          content:
            text/javascript:
              schema: { type: string }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/navigate:
    post:
      tags: [Navigation]
      operationId: navigate
      security:
        - bearer: [plan]
      summary: One UAV's next speed and heading towards a goal through a city, from its ray readings or the obstacles.
      description: >
        Navigators dqn, ddpg, rdpg (trained, bundled), astar (needs the map) and potential (rays
        only). Send either `rays` (as many as the navigator reads, right to left over its fan) or
        the map (`obstacles` with `area`, and/or a loaded `scenario` whose no-fly zones are
        obstacles); the rays are then cast from the map. Calls with the same `uav_id` continue one
        transit: rdpg keeps its recent history and astar its plan, at most as many UAVs as the
        swarm store holds (least recently used forgotten first).
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/NavigateRequest' }
            examples:
              rdpg_with_obstacles:
                summary: "RDPG, the rays cast from two sent obstacles"
                value: {
                    "navigator": "rdpg",
                    "uav_id": "u7",
                    "position": {
                      "x": 20,
                      "y": 30
                    },
                    "heading": 0.3,
                    "goal": {
                      "x": 180,
                      "y": 150
                    },
                    "area": {
                      "width": 200,
                      "height": 200
                    },
                    "obstacles": [
                      {
                        "shape": "circle",
                        "x": 60,
                        "y": 50,
                        "radius": 8
                      },
                      {
                        "shape": "rect",
                        "x": 110,
                        "y": 90,
                        "half_width": 10,
                        "half_height": 6
                      }
                    ]
                  }
      responses:
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '429': { $ref: '#/components/responses/TooManyRequests' }
        '200':
          description: The command for the next step.
          content:
            application/json:
              schema: { $ref: '#/components/schemas/NavigateResponse' }
              examples:
                rdpg_with_obstacles:
                  summary: "The next step"
                  value: {
                      "navigator": "rdpg",
                      "uav_id": "u7",
                      "speed": 4.0,
                      "heading": 0.799864,
                      "yaw": 0.499864,
                      "yaw_command": 0.954669,
                      "shielded": false,
                      "goal_distance": 200.0,
                      "goal_bearing": 0.343501,
                      "reached": false,
                      "rays": [
                        30.7659,
                        30.2377,
                        33.7266,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        40.0,
                        27.263
                      ],
                      "steps": 1
                    }
        '400': { $ref: '#/components/responses/BadRequest' }
        '405': { $ref: '#/components/responses/MethodNotAllowed' }
        '413': { $ref: '#/components/responses/TooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '500': { $ref: '#/components/responses/Internal' }
        '503': { $ref: '#/components/responses/Unavailable' }
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: |
        `Authorization: Bearer <token>`, when the service is started with `--tokens FILE`
        (docs/security.md). Each token has scopes: `plan` for the planning routes, `read` for
        the dashboard's GET routes and `/metrics`, `admin` for everything. The scope an
        operation needs is listed in its `security`. Without `--tokens` the service listens on
        loopback only and asks for no token.
  headers:
    Deprecation:
      description: |
        RFC 9745: this route is deprecated, since the date given as `@` and Unix seconds
        (`@1797206400` is 2026-12-14T00:00:00Z). It keeps working; move to its successor.
      required: true
      schema: { type: string, pattern: '^@-?[0-9]+$' }
    SuccessorLink:
      description: |
        RFC 8288 links: the route that replaces this one (`rel="successor-version"`) and the
        documentation of the change (`rel="deprecation"`).
      required: true
      schema: { type: string }
  responses:
    Unauthorized:
      description: |
        No token, a token this service does not know, or an Authorization header that is not
        `Bearer` (`unauthorized`). The token is never echoed.
      headers:
        WWW-Authenticate:
          description: '`Bearer realm="skycover"` (with `error="invalid_token"` for an unknown token).'
          schema: { type: string }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    Forbidden:
      description: The token is known but lacks the scope this operation needs (`forbidden`; the message names the scope).
      headers:
        WWW-Authenticate:
          description: '`Bearer realm="skycover", error="insufficient_scope", scope="..."`.'
          schema: { type: string }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    TooManyRequests:
      description: |
        The token is over its own limits: its request rate (`rate_limited`) or its share of
        requests in flight (`token_in_flight`). Other tokens are not affected.
      headers:
        Retry-After:
          description: Seconds to wait before retrying.
          schema: { type: integer }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    BadRequest:
      description: Malformed JSON (syntax, trailing characters, numbers out of range such as 1e400).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    NotFound:
      description: No such resource, scenario or swarm.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
          examples:
            unknown_scenario:
              summary: "A scenario that is not loaded"
              value: {
                  "error": {
                    "code": "unknown_scenario",
                    "message": "unknown scenario \"nope\"; known scenarios: large-n200, paper-n15, paper-n20, urban-nofly-n20"
                  }
                }
    MethodNotAllowed:
      description: The path exists but not with this method.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    BodyTimeout:
      description: |
        The body did not arrive within the body-read timeout (5 s by default; `body_timeout`).
        Bodies are read whole before a request takes an in-flight slot; the connection is closed.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    TooLarge:
      description: The body exceeds the limit (2 MiB by default).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    UnsupportedMediaType:
      description: |
        The body is not sent as application/json (`unsupported_media_type`), or is sent with a
        Content-Encoding other than identity (`unsupported_content_encoding`).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    Unprocessable:
      description: |
        Well-formed JSON that cannot be served: wrong types, missing or unknown fields,
        out-of-area or negative values, duplicate or missing ids, an empty or oversized swarm, a
        swarm size a policy was not trained for (`swarm_size`), an unknown scenario or planner,
        duplicate keys in an inline scenario, or a request whose estimated work (from N, the
        grid, the field and the samples per period) exceeds the service's budget
        (`scenario_too_large`; the message gives the estimate and the budget, 1e8 work units
        by default). Quoted values are cut to 40 characters.
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
          examples:
            unknown_planner:
              summary: "A planner that is not loaded"
              value: {
                  "error": {
                    "code": "unknown_planner",
                    "message": "unknown planner \"nope\"; loaded planners: convex, convex-disc, ddpg, ddpg:general, ddpg:paper-n15, ddpg:paper-n20, hover, lawnmower, lloyd",
                    "field": "planner"
                  }
                }
    Internal:
      description: A bug on the server side (a panic is caught and reported like this).
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
    Unavailable:
      description: |
        Overloaded (`overloaded`: the in-flight limit, or the costly lane's queue for convex,
        DDPG and inline scenarios), timed out (`timeout`: the work is cancelled), shutting down
        (`shutting_down`), still loading (`not_ready`), or, on the `/v1/swarms` routes, the
        swarm store (Redis) not answering (`swarm_store_unavailable`).
      headers:
        Retry-After:
          description: Seconds to wait before retrying (on `overloaded` and `timeout`).
          schema: { type: integer }
      content:
        application/json:
          schema: { $ref: '#/components/schemas/ErrorBody' }
  schemas:
    ErrorBody:
      type: object
      additionalProperties: false
      required: [error]
      properties:
        error:
          type: object
          additionalProperties: false
          required: [code, message]
          properties:
            code: { type: string, description: "Machine-readable kind, e.g. malformed_json, invalid_body, invalid_value, duplicate_id, missing_id, unknown_id, swarm_size, unknown_scenario, unknown_planner, unknown_controller, body_too_large, unsupported_media_type, not_found, method_not_allowed, overloaded, timeout, not_ready, swarm_store_unavailable, internal." }
            message: { type: string, description: "What was wrong and what was expected." }
            field: { type: string, description: "JSON path of the offending field (uavs[3].x)." }
    UavState:
      type: object
      additionalProperties: false
      required: [id, x, y]
      properties:
        id: { type: string, minLength: 1, maxLength: 64 }
        x: { type: number, description: "East (m), inside the area [0, width]; up to tau v_max outside is clamped with a warning, farther is 422." }
        y: { type: number, description: "North (m), inside the area [0, height]; up to tau v_max outside is clamped with a warning, farther is 422." }
        sensed: { type: number, description: "phi over the last period (Eq. 7), >= 0; a hover's when absent. Down to -0.1 M delta_max is read as 0 with a warning, lower is 422." }
        accuracy_m: { type: number, exclusiveMinimum: 0, maximum: 1000, description: "The receiver's horizontal accuracy (m, one standard deviation per axis): the position track weighs this report by it. Absent: the track estimates it from how the swarm's reports scatter around their predictions." }
        holds: { type: boolean, default: false, description: "This UAV will not follow a command this period (its autopilot is in a mode that takes none, or a pilot has it): it is planned hovering where it is, like a UAV that did not report, and the rest of the plan is repaired around it (its command in the answer is hover)." }
    UavCommand:
      type: object
      additionalProperties: false
      required: [id, speed, heading]
      properties:
        id: { type: string, minLength: 1, maxLength: 64 }
        speed: { type: number, minimum: 0, description: "Speed (m/s) in [0, v_max]." }
        heading: { type: number, minimum: 0, maximum: 6.283185307179586, description: "Heading (rad) counter-clockwise from east." }
    ScenarioFile:
      type: object
      description: A scenario file (see `skycover scenario NAME`); only `field` and the swarm size are required.
      additionalProperties: false
      properties:
        name: { type: string }
        description: { type: string }
        area:
          type: object
          properties: { width: { type: number }, height: { type: number } }
        uav_count: { type: integer, minimum: 0 }
        sink: { type: integer, minimum: 0 }
        sink_moves: { type: boolean }
        hub:
          type: object
          properties: { x: { type: number }, y: { type: number } }
        start: { type: object }
        r_s: { type: number }
        r_c: { type: number }
        link_margin: { type: number, description: "Planners keep links within r_c - link_margin (m); default 10, or r_c / 4 if smaller." }
        report_smoothing: { type: number, minimum: 0, exclusiveMaximum: 1, description: "With a swarm_id, weight of the position predicted from the last command when a reported one is blended with it; default 0 (off)." }
        position_filter: { type: string, enum: [track, smoothing, raw], description: "With a swarm_id, how reports become the positions planned with: track (a Kalman filter per UAV, the default), smoothing (the fixed blend of report_smoothing; the default when report_smoothing is above 0) or raw." }
        track_process_sd: { type: number, minimum: 0.01, maximum: 100, description: "The position track's process noise (m per axis per period): how far a UAV may stray from its commanded step. Default 1." }
        adaptive_margin: { type: number, minimum: 0, maximum: 10, description: "With a swarm_id, plan links within r_c minus the larger of link_margin and this many standard deviations of a link's error, as the scatter of the reports around their predictions implies it (at most r_c / 2); default 4, 0 = off." }
        e0: { type: number }
        tau: { type: number }
        v_max: { type: number }
        f: { type: number }
        episode_length: { type: integer }
        field:
          type: array
          items:
            type: object
            properties:
              x: { type: number }
              y: { type: number }
              sigma: { type: number }
              beta: { type: number }
        no_fly_zones:
          type: array
          items:
            type: object
            properties:
              x: { type: number }
              y: { type: number }
              radius: { type: number }
        no_fly_clearance: { type: number, minimum: 0, description: "Clearance (m) a path turned away from a no-fly zone keeps from its edge (default 1); with a swarm_id widened to adaptive_margin standard deviations of a report's error." }
        reward: { type: object }
        metrics: { type: object }
        seed: { type: integer, minimum: 0 }
        field_knowledge: { type: string, enum: [known, sensed, prior], description: "What planners are told of field: known (they read it; default), sensed (nothing: they plan on a belief fitted to the reports' sensed values, which every report must then carry), prior (field is a prior the sensed values correct)." }
        belief: { type: object, description: "Settings of the field belief in sensed and prior mode (docs/blindness.md): length_scale_m, weight_std, noise_floor, noise_rel, forgetting, explore_weight, explore_periods, explore_share_weight, explore_share_floor, explore_frontier_m." }
        drift: { type: object, description: "How the field drifts in closed-loop runs (vx, vy in m/s, growth per second); the service plans with field as given." }
    BeliefGrid:
      type: object
      additionalProperties: false
      required: [swarm_id, scenario, area, nx, ny, cell_w, cell_h, mean, std, unexplored, unexplored_share, periods, observations]
      properties:
        swarm_id: { type: string }
        scenario: { type: string }
        area: { $ref: '#/components/schemas/Area' }
        nx: { type: integer, minimum: 1 }
        ny: { type: integer, minimum: 1 }
        cell_w: { type: number, minimum: 0 }
        cell_h: { type: number, minimum: 0 }
        mean: { type: array, items: { type: number }, description: "The belief's mean at each cell centre (without a prior field), nx * ny values, row-major with y outer (row 0 south); may be negative." }
        std: { type: array, items: { type: number, minimum: 0 }, description: "Its standard deviation there." }
        unexplored: { type: array, items: { type: boolean }, description: "Per cell, whether its standard deviation is still above half the prior's: ground the swarm has not explored." }
        unexplored_share: { type: number, minimum: 0, maximum: 1, description: "Share of the cells that are unexplored." }
        periods: { type: integer, minimum: 0 }
        observations: { type: integer, minimum: 0 }
    PlanRequest:
      type: object
      additionalProperties: false
      required: [scenario, planner, uavs]
      properties:
        swarm_id: { type: string, minLength: 1, maxLength: 64, description: "Records the call in this swarm's history." }
        scenario:
          description: A loaded scenario's name, or an inline scenario object.
          oneOf:
            - { type: string }
            - { $ref: '#/components/schemas/ScenarioFile' }
        planner: { type: string, description: "A loaded planner's name (hover, lloyd, convex, lawnmower, ddpg...)." }
        uavs:
          type: array
          minItems: 1
          maxItems: 1000
          items: { $ref: '#/components/schemas/UavState' }
        sink: { type: string, description: "Id of the sink UAV; default: the scenario's sink index." }
    RewardTerms:
      type: object
      additionalProperties: false
      description: >-
        Unweighted reward terms of the period (docs/model.md): I, Eq. 8's S, C, E (J), K, and Q_c (the
        share of interest mass within r_s of a UAV connected to the sink, used by the `coverage`
        reward mode).
      required: [interest, spread, connected, energy_j, collisions, coverage_connected]
      properties:
        interest: { type: number }
        spread: { type: number }
        connected: { type: number }
        energy_j: { type: number }
        collisions: { type: number }
        coverage_connected: { type: number, minimum: 0, maximum: 1 }
    CoverageMetrics:
      type: object
      additionalProperties: false
      required: [coverage_interest, coverage_area, connected_fraction, lloyd_cost, energy_j, collisions]
      properties:
        coverage_interest: { type: number, minimum: 0, maximum: 1 }
        coverage_area: { type: number, minimum: 0, maximum: 1 }
        connected_fraction: { type: number, minimum: 0, maximum: 1 }
        lloyd_cost: { type: number, minimum: 0 }
        energy_j: { type: number, minimum: 0 }
        collisions: { type: number, minimum: 0 }
    PlanMetrics:
      type: object
      additionalProperties: false
      required: [scenario, terms, reward_mode, reward, coverage]
      properties:
        scenario: { type: string }
        terms: { $ref: '#/components/schemas/RewardTerms' }
        reward_mode: { type: string }
        reward: { type: number }
        coverage: { $ref: '#/components/schemas/CoverageMetrics' }
    PlanResponse:
      type: object
      additionalProperties: false
      required: [commands, planner, metrics, elapsed_ms, valid_for_s, link_margin_m, warnings, recovering, missing, no_fly]
      properties:
        commands:
          type: array
          items: { $ref: '#/components/schemas/UavCommand' }
        planner: { type: string }
        policy: { type: string, description: "The trained policy that planned, for planners that run one (ddpg: ddpg:general for any N; ddpg:paper-n20 when named)." }
        fallback: { type: string, description: "Why the planner fell back to a safe plan." }
        metrics: { $ref: '#/components/schemas/PlanMetrics' }
        elapsed_ms: { type: number, minimum: 0, description: "Wall time of validating the reports, planning and scoring (ms): timing.plan_ms." }
        timing:
          type: object
          additionalProperties: false
          required: [queued_ms, prepare_ms, plan_ms]
          description: "Where the service spent the request's time; what a client measures beyond their sum is the network and reading and parsing the body."
          properties:
            queued_ms: { type: number, minimum: 0, description: "From the handler starting to the job starting: reading the swarm's memory from the store, waiting for a thread of the request's lane and the hop to it (ms)." }
            prepare_ms: { type: number, minimum: 0, description: "Validating and preparing an inline scenario seen for the first time; 0 for a named or already prepared one (ms)." }
            plan_ms: { type: number, minimum: 0, description: "Validating the reports, planning and scoring: elapsed_ms (ms)." }
        valid_for_s: { type: number, minimum: 0, description: "How long the commands are valid (s): the control period tau. Hold position after it." }
        link_margin_m: { type: number, minimum: 0, description: "The link margin planned with (m): the scenario's link_margin, or wider when adaptive_margin widened it to the spread of the swarm's reports (swarm_id)." }
        warnings:
          type: array
          description: Reported values accepted after clamping.
          items: { $ref: '#/components/schemas/InputWarning' }
        recovering:
          type: array
          description: UAVs being steered back toward the swarm (planners that keep it connected; empty for hover and lloyd).
          items: { $ref: '#/components/schemas/RecoveringUav' }
        missing:
          type: array
          description: UAVs of the swarm's previous call absent from this one (needs swarm_id), planned around where they are assumed to hold.
          items: { $ref: '#/components/schemas/MissingUav' }
        no_fly:
          type: array
          description: UAVs reported inside a no-fly zone, each steered out by the shortest way (a sink that does not move is only reported). Every collision the metrics predict comes with one. No planner's command enters a zone.
          items: { $ref: '#/components/schemas/NoFlyUav' }
        track:
          type: object
          additionalProperties: false
          description: With a swarm_id and position_filter track (the default) - each reported UAV's estimated position (the one planned with) and its uncertainty.
          required: [measurement_sd_m, uavs]
          properties:
            measurement_sd_m: { type: number, minimum: 0, description: "The report error (m, per axis) assumed for reports without accuracy_m, estimated from the innovations." }
            uavs:
              type: array
              items:
                type: object
                additionalProperties: false
                required: [id, x, y, sd_m, report]
                properties:
                  id: { type: string }
                  x: { type: number }
                  y: { type: number }
                  sd_m: { type: number, minimum: 0, description: "Standard deviation of the estimate per axis (m)." }
                  report: { type: string, enum: [started, fused, restarted, rejected], description: "started - first report; fused - weighed with the prediction; restarted - the UAV did not fly as commanded, the track restarts at the report; rejected - a jump no UAV can fly in a period, the prediction kept (a second such report in a row is followed)." }
        memory_note: { type: string, description: "Present when the call carried no swarm_id - nothing is remembered between calls, so the reports were planned as they are." }
        field:
          type: object
          additionalProperties: false
          description: Present when the scenario does not know its field (field_knowledge sensed or prior) - what the plan had learned of it. The metrics then score the plan on the belief, the service having no other field.
          required: [knowledge, unexplored_share, periods, observations, remembered]
          properties:
            knowledge: { type: string, enum: [sensed, prior] }
            unexplored_share: { type: number, minimum: 0, maximum: 1, description: "Share of the area whose belief is still about as uncertain as the prior." }
            periods: { type: integer, minimum: 0 }
            observations: { type: integer, minimum: 0 }
            remembered: { type: boolean, description: "Whether the belief came from this swarm's earlier calls (swarm_id); false: from this call's values alone." }
    InputWarning:
      type: object
      additionalProperties: false
      required: [id, field, reported, used, message]
      properties:
        id: { type: string }
        field: { type: string, description: "JSON path of the field (uavs[3].x)." }
        reported: { type: number }
        used: { type: number, description: "The value planned with." }
        message: { type: string }
    NoFlyUav:
      type: object
      additionalProperties: false
      required: [id, zone, depth_m, inside_after, message]
      properties:
        id: { type: string }
        zone: { type: integer, minimum: 0, description: "Index of the zone it is deepest in (the scenario's no_fly_zones)." }
        depth_m: { type: number, minimum: 0, description: "How far inside the zone's edge it was reported (m)." }
        inside_after: { type: boolean, description: "Whether it is still inside after this period (a zone deeper than one period's flight, or a sink that does not move)." }
        message: { type: string }
    RecoveringUav:
      type: object
      additionalProperties: false
      required: [id, reason, toward, distance_m]
      properties:
        id: { type: string }
        reason: { type: string, enum: [disconnected, beyond_margin], description: "disconnected: no path to the sink within r_c; beyond_margin: a path within r_c but none within r_c - link_margin." }
        toward: { type: string, description: "Id of the tightly connected UAV it is steered toward." }
        distance_m: { type: number, minimum: 0 }
    MissingUav:
      type: object
      additionalProperties: false
      required: [id, calls, x, y]
      properties:
        id: { type: string }
        calls: { type: integer, minimum: 1, description: "Calls in a row without its report." }
        x: { type: number, description: "East (m) it is assumed to hold." }
        y: { type: number, description: "North (m) it is assumed to hold." }
    EvaluateRequestV2:
      type: object
      additionalProperties: false
      required: [scenario, uavs]
      properties:
        scenario:
          description: A loaded scenario's name (GET /v1/scenarios), or an inline scenario object, as in POST /v1/plan.
          oneOf:
            - { type: string }
            - { $ref: '#/components/schemas/ScenarioFile' }
        uavs:
          type: array
          minItems: 1
          maxItems: 1000
          items: { $ref: '#/components/schemas/UavState' }
        commands:
          type: array
          items: { $ref: '#/components/schemas/UavCommand' }
        sink: { type: string }
    EvaluateRequest:
      type: object
      additionalProperties: false
      required: [uavs]
      properties:
        scenario:
          description: A loaded scenario's name, or an inline scenario object; default paper-n20.
          oneOf:
            - { type: string }
            - { $ref: '#/components/schemas/ScenarioFile' }
        uavs:
          type: array
          minItems: 1
          maxItems: 1000
          items: { $ref: '#/components/schemas/UavState' }
        commands:
          type: array
          items: { $ref: '#/components/schemas/UavCommand' }
        sink: { type: string }
    UavOutcome:
      type: object
      additionalProperties: false
      required: [id, x, y, sensed, connected, hops, path_m, in_no_fly_zone]
      properties:
        id: { type: string }
        x: { type: number }
        y: { type: number }
        sensed: { type: number, minimum: 0 }
        connected: { type: boolean }
        hops: { type: [integer, 'null'], minimum: 0 }
        path_m: { type: [number, 'null'], minimum: 0 }
        in_no_fly_zone: { type: boolean }
    EvaluateResponse:
      type: object
      deprecated: true
      description: The answer of the deprecated `POST /v1/evaluate`; `POST /v2/evaluate` answers EvaluateV2Response.
      additionalProperties: false
      required: [scenario, uavs, terms, reward_mode, reward, metrics]
      properties:
        scenario: { type: string }
        uavs:
          type: array
          items: { $ref: '#/components/schemas/UavOutcome' }
        terms: { $ref: '#/components/schemas/RewardTerms' }
        reward_mode: { type: string }
        reward: { type: number }
        metrics: { $ref: '#/components/schemas/CoverageMetrics' }
        warnings:
          type: array
          description: Reported values accepted after clamping; absent when none.
          items: { $ref: '#/components/schemas/InputWarning' }
    EvaluateV2Response:
      type: object
      additionalProperties: false
      required: [uavs, metrics, warnings]
      properties:
        uavs:
          type: array
          items: { $ref: '#/components/schemas/UavOutcome' }
        metrics: { $ref: '#/components/schemas/PlanMetrics' }
        warnings:
          type: array
          description: Reported values accepted after clamping (an empty list when none).
          items: { $ref: '#/components/schemas/InputWarning' }
    ScenarioSummary:
      type: object
      additionalProperties: false
      required: [name, n, description]
      properties:
        name: { type: string }
        n: { type: integer, minimum: 0 }
        description: { type: string }
    ScenarioList:
      type: object
      additionalProperties: false
      required: [default, scenarios]
      properties:
        default: { type: string }
        scenarios:
          type: array
          items: { $ref: '#/components/schemas/ScenarioSummary' }
    PlannerInfo:
      type: object
      additionalProperties: false
      required: [name, description]
      properties:
        name: { type: string }
        description: { type: string }
        n: { type: integer, minimum: 1, description: "The one swarm size a policy accepts." }
    PlannerList:
      type: object
      additionalProperties: false
      required: [planners]
      properties:
        planners:
          type: array
          items: { $ref: '#/components/schemas/PlannerInfo' }
    SwarmRecord:
      type: object
      additionalProperties: false
      required: [time_ms, planner, coverage_interest, connected_fraction, energy_j, reward]
      properties:
        time_ms: { type: integer, minimum: 0, description: "Unix time (ms)." }
        planner: { type: string }
        coverage_interest: { type: number }
        connected_fraction: { type: number }
        energy_j: { type: number }
        reward: { type: number }
    SwarmSummary:
      type: object
      additionalProperties: false
      required: [swarm_id, scenario, calls, last]
      properties:
        swarm_id: { type: string }
        scenario: { type: string }
        calls: { type: integer, minimum: 1 }
        last: { $ref: '#/components/schemas/SwarmRecord' }
    SwarmList:
      type: object
      additionalProperties: false
      required: [swarms, max_swarms, history_len, evicted]
      properties:
        swarms:
          type: array
          items: { $ref: '#/components/schemas/SwarmSummary' }
        max_swarms: { type: integer, minimum: 1 }
        history_len: { type: integer, minimum: 1 }
        evicted: { type: integer, minimum: 0 }
    SwarmMetrics:
      type: object
      additionalProperties: false
      required: [swarm_id, scenario, calls, history, last_positions, last_commands]
      properties:
        swarm_id: { type: string }
        scenario: { type: string }
        calls: { type: integer, minimum: 1 }
        history:
          type: array
          items: { $ref: '#/components/schemas/SwarmRecord' }
        last_positions:
          type: array
          items: { $ref: '#/components/schemas/UavState' }
        last_commands:
          type: array
          items: { $ref: '#/components/schemas/UavCommand' }
    Area:
      type: object
      additionalProperties: false
      required: [width, height]
      properties:
        width: { type: number, minimum: 0 }
        height: { type: number, minimum: 0 }
    NoFlyZone:
      type: object
      additionalProperties: false
      required: [x, y, radius]
      properties:
        x: { type: number }
        y: { type: number }
        radius: { type: number, minimum: 0 }
    SwarmStateView:
      type: object
      additionalProperties: false
      required: [swarm_id, scenario, calls, last, area, r_s, r_c, sink, positions, commands, connected, links, links_truncated, no_fly_zones, tracks]
      properties:
        swarm_id: { type: string }
        scenario: { type: string }
        calls: { type: integer, minimum: 1 }
        last: { $ref: '#/components/schemas/SwarmRecord' }
        area: { $ref: '#/components/schemas/Area' }
        r_s: { type: number, minimum: 0, description: "Sensing radius (m)." }
        r_c: { type: number, minimum: 0, description: "Radio range (m)." }
        sink: { type: integer, minimum: 0, description: "Index of the sink in `positions`." }
        positions:
          type: array
          items: { $ref: '#/components/schemas/UavState' }
        commands:
          type: array
          items: { $ref: '#/components/schemas/UavCommand' }
        connected:
          type: array
          description: Per UAV of `positions`, whether it reaches the sink over radio links.
          items: { type: boolean }
        links:
          type: array
          description: Radio links as index pairs [i, j] into `positions`, i < j.
          items:
            type: array
            minItems: 2
            maxItems: 2
            items: { type: integer, minimum: 0 }
        links_truncated: { type: boolean }
        no_fly_zones:
          type: array
          items: { $ref: '#/components/schemas/NoFlyZone' }
        tracks:
          type: array
          description: "Where the swarm's position tracks put each UAV after the last call (what the next plan starts from, missing UAVs included), with each estimate's standard deviation per axis; empty when the swarm keeps no tracks (position_filter raw or smoothing)."
          items:
            type: object
            additionalProperties: false
            required: [id, x, y, sd_m]
            properties:
              id: { type: string }
              x: { type: number }
              y: { type: number }
              sd_m: { type: number, minimum: 0 }
    FieldGrid:
      type: object
      additionalProperties: false
      required: [scenario, area, nx, ny, cell_w, cell_h, max, values, no_fly_zones, hub]
      properties:
        scenario: { type: string }
        area: { $ref: '#/components/schemas/Area' }
        nx: { type: integer, minimum: 1, maximum: 200 }
        ny: { type: integer, minimum: 1, maximum: 200 }
        cell_w: { type: number, minimum: 0 }
        cell_h: { type: number, minimum: 0 }
        max: { type: number, minimum: 0, description: "Largest value in `values`." }
        values:
          type: array
          description: delta at each cell centre, nx * ny values, row-major with y outer (row 0 south).
          items: { type: number, minimum: 0 }
        no_fly_zones:
          type: array
          items: { $ref: '#/components/schemas/NoFlyZone' }
        hub:
          type: object
          additionalProperties: false
          required: [x, y]
          properties: { x: { type: number }, y: { type: number } }
    Health:
      type: object
      additionalProperties: false
      required: [status]
      properties:
        status: { type: string, enum: [ok, ready] }
        swarm_store:
          description: >
            `/readyz` only: the swarm store's state. The service stays ready while the store is
            unavailable (planning answers without it); the swarm routes answer 503
            `swarm_store_unavailable` until it is back.
          type: object
          additionalProperties: false
          required: [backend, state]
          properties:
            backend: { type: string, enum: [memory, redis] }
            state: { type: string, enum: [up, unavailable] }
            error: { type: string, description: "Why the store is unavailable." }
    LandState:
      type: object
      additionalProperties: false
      required: [x, y, z, vx, vy]
      properties:
        x: { type: number, description: "East (m)." }
        y: { type: number, description: "North (m)." }
        z: { type: number, description: "Up (m); relative: the UAV's altitude above the platform's surface." }
        vx: { type: number, description: "East velocity (m/s)." }
        vy: { type: number, description: "North velocity (m/s)." }
    LandRequest:
      type: object
      additionalProperties: false
      description: "Either relative (with platform_velocity when the controller feeds it forward), or uav and platform. Every number finite, magnitude at most 1e5."
      properties:
        controller: { type: string, enum: [ddpg, pd], default: ddpg }
        relative: { $ref: '#/components/schemas/LandState' }
        platform_velocity:
          type: object
          additionalProperties: false
          required: [vx, vy]
          properties:
            vx: { type: number, description: "East (m/s)." }
            vy: { type: number, description: "North (m/s)." }
        uav: { $ref: '#/components/schemas/LandState' }
        platform: { $ref: '#/components/schemas/LandState' }
        contact: { type: boolean, default: false, description: "The platform's contact sensor." }
    LandResponse:
      type: object
      additionalProperties: false
      required: [controller, vx, vy, vz, relative, touchdown]
      properties:
        controller: { type: string }
        vx: { type: number, description: "East velocity reference (m/s)." }
        vy: { type: number, description: "North velocity reference (m/s)." }
        vz: { type: number, description: "Vertical velocity reference (m/s, negative down): the constant descent." }
        relative: { $ref: '#/components/schemas/LandState' }
        touchdown: { type: boolean, description: "At or below the platform's surface, or the contact sensor set." }
    NavPoint:
      type: object
      additionalProperties: false
      required: [x, y]
      properties:
        x: { type: number, description: 'East (m).' }
        y: { type: number, description: 'North (m).' }
    Obstacle:
      oneOf:
        - type: object
          additionalProperties: false
          required: [shape, x, y, radius]
          properties:
            shape: { const: circle }
            x: { type: number }
            y: { type: number }
            radius: { type: number, exclusiveMinimum: 0 }
        - type: object
          additionalProperties: false
          required: [shape, x, y, half_width, half_height]
          properties:
            shape: { const: rect }
            x: { type: number }
            y: { type: number }
            half_width: { type: number, exclusiveMinimum: 0 }
            half_height: { type: number, exclusiveMinimum: 0 }
    NavigateRequest:
      type: object
      additionalProperties: false
      required: [position, heading, goal]
      properties:
        navigator: { type: string, description: 'dqn (default), ddpg, rdpg, astar, potential.' }
        uav_id: { type: string, minLength: 1, maxLength: 64 }
        reset: { type: boolean, default: false }
        position: { $ref: '#/components/schemas/NavPoint' }
        heading: { type: number, description: 'Radians, counter-clockwise from east.' }
        goal: { $ref: '#/components/schemas/NavPoint' }
        rays: { type: array, items: { type: number, minimum: 0 }, description: 'Ray readings (m), right to left.' }
        obstacles: { type: array, items: { $ref: '#/components/schemas/Obstacle' }, maxItems: 2000 }
        area: { $ref: '#/components/schemas/Area' }
        scenario: { type: string }
        turn_rate: { type: number, exclusiveMinimum: 0, maximum: 100, description: 'The airframe''s turn rate (radians/s) when it flies arcs: the shield checks the arc. Default: the navigator''s settings.' }
        shield: { type: boolean, default: true, description: 'Pass the command through the ray shield (never a step into a ray shorter than the step plus the UAV radius plus 0.5 m).' }
    NavigateResponse:
      type: object
      additionalProperties: false
      required: [navigator, speed, heading, yaw, yaw_command, shielded, goal_distance, goal_bearing, reached, rays, steps]
      properties:
        navigator: { type: string }
        uav_id: { type: string }
        speed: { type: number, minimum: 0, description: 'm/s; less when the ray shield slows the UAV down, 0 once at the goal.' }
        heading: { type: number, minimum: 0, exclusiveMaximum: 6.283185307179587 }
        yaw: { type: number, description: 'Heading change (radians, left positive).' }
        yaw_command: { type: number, minimum: -1, maximum: 1 }
        shielded: { type: boolean, description: 'Whether the ray shield changed the navigator''s command.' }
        goal_distance: { type: number, minimum: 0 }
        goal_bearing: { type: number, minimum: -3.1415926535897936, maximum: 3.1415926535897936 }
        reached: { type: boolean }
        rays: { type: array, items: { type: number, minimum: 0 } }
        steps: { type: integer, minimum: 1 }
