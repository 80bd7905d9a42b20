"""A small typed client of the skycover HTTP service (``skycover serve``; api/openapi.yaml).

Standard library only (``urllib``). Every method returns the parsed JSON body; an error answer
raises ``ApiError`` with the service's ``code``, ``message`` and ``field``.

    from skycover.client import Client
    c = Client("http://127.0.0.1:8080")                       # a service without --tokens
    c = Client("https://sink.example.org:8443", token="...")  # Authorization: Bearer ...
    r = c.plan("paper-n20", "convex", [{"id": "u0", "x": 500, "y": 500}, ...], swarm_id="demo")
    for cmd in r["commands"]: ...
"""

from __future__ import annotations

import json
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Mapping, Optional, Sequence, TypedDict, Union

__all__ = ["ApiError", "Client", "Command", "PlanResponse", "Uav"]


class Uav(TypedDict, total=False):
    """One UAV's report: ``id``, ``x``, ``y`` (m) and optionally ``sensed``."""

    id: str
    x: float
    y: float
    sensed: float


class Command(TypedDict):
    """One UAV's command: speed (m/s) in [0, v_max], heading (rad) in [0, 2 pi)."""

    id: str
    speed: float
    heading: float


class PlanResponse(TypedDict, total=False):
    """``POST /v1/plan``'s answer."""

    commands: list[Command]
    planner: str
    fallback: str
    metrics: dict[str, Any]
    elapsed_ms: float


class ApiError(Exception):
    """An error answer of the service: HTTP status, and the body's code, message and field."""

    def __init__(self, status: int, code: str, message: str, field: Optional[str] = None) -> None:
        super().__init__(f"{status} {code}: {message}" + (f" (field {field})" if field else ""))
        self.status = status
        self.code = code
        self.message = message
        self.field = field


class Client:
    """A client of one service. ``timeout`` in seconds per request (default 30); ``token``, for a
    service started with ``--tokens``, is sent as ``Authorization: Bearer`` (docs/security.md)."""

    def __init__(
        self, base_url: str = "http://127.0.0.1:8080", timeout: float = 30.0, token: Optional[str] = None
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.timeout = timeout
        self.token = token

    def _request(self, method: str, path: str, body: Optional[Any] = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base_url + path, data=data, method=method)
        if data is not None:
            req.add_header("content-type", "application/json")
        if self.token is not None:
            req.add_header("authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                text = r.read().decode()
                ctype = r.headers.get("content-type", "")
        except urllib.error.HTTPError as e:
            raw = e.read().decode(errors="replace")
            try:
                err = json.loads(raw)["error"]
                raise ApiError(e.code, err.get("code", "error"), err.get("message", raw), err.get("field")) from None
            except (ValueError, KeyError, TypeError):
                raise ApiError(e.code, "http_error", raw or str(e)) from None
        return json.loads(text) if "json" in ctype else text

    def plan(
        self,
        scenario: Union[str, Mapping[str, Any]],
        planner: str,
        uavs: Sequence[Uav],
        *,
        swarm_id: Optional[str] = None,
        sink: Optional[str] = None,
    ) -> PlanResponse:
        """``POST /v1/plan``: one command per UAV for the next control period. ``scenario`` is a
        loaded scenario's name or an inline scenario dict."""
        body: dict[str, Any] = {"scenario": scenario, "planner": planner, "uavs": list(uavs)}
        if swarm_id is not None:
            body["swarm_id"] = swarm_id
        if sink is not None:
            body["sink"] = sink
        return self._request("POST", "/v1/plan", body)

    def evaluate(
        self,
        uavs: Sequence[Uav],
        commands: Optional[Sequence[Command]] = None,
        *,
        scenario: Optional[Union[str, dict[str, Any]]] = None,
        sink: Optional[str] = None,
        api: str = "v1",
    ) -> dict[str, Any]:
        """``POST /{api}/evaluate``: apply one period and score it. ``api="v1"`` (default, the
        answer scripts already read; that route is deprecated, and reads no ``scenario`` as
        ``paper-n20``) or ``api="v2"``, whose ``metrics`` is the object ``plan`` answers
        (``scenario``, ``terms``, ``reward_mode``, ``reward``, ``coverage``) and which needs
        ``scenario``: a loaded name or an inline scenario dict."""
        if api not in ("v1", "v2"):
            raise ValueError(f'api: expected "v1" or "v2", got {api!r}')
        if api == "v2" and scenario is None:
            raise ValueError('api="v2" needs scenario=: a loaded scenario\'s name (see scenarios()) or an inline scenario dict')
        body: dict[str, Any] = {"uavs": list(uavs)}
        if commands is not None:
            body["commands"] = list(commands)
        if scenario is not None:
            body["scenario"] = scenario
        if sink is not None:
            body["sink"] = sink
        return self._request("POST", f"/{api}/evaluate", body)

    def scenarios(self) -> dict[str, Any]:
        """``GET /v1/scenarios``."""
        return self._request("GET", "/v1/scenarios")

    def scenario(self, name: str) -> dict[str, Any]:
        """``GET /v1/scenarios/{name}``: the resolved scenario."""
        return self._request("GET", "/v1/scenarios/" + urllib.parse.quote(name, safe=""))

    def planners(self) -> dict[str, Any]:
        """``GET /v1/planners``."""
        return self._request("GET", "/v1/planners")

    def swarms(self) -> dict[str, Any]:
        """``GET /v1/swarms``."""
        return self._request("GET", "/v1/swarms")

    def swarm_metrics(self, swarm_id: str) -> dict[str, Any]:
        """``GET /v1/swarms/{id}/metrics``."""
        return self._request("GET", f"/v1/swarms/{urllib.parse.quote(swarm_id, safe='')}/metrics")

    def swarm_state(self, swarm_id: str) -> dict[str, Any]:
        """``GET /v1/swarms/{id}/state``."""
        return self._request("GET", f"/v1/swarms/{urllib.parse.quote(swarm_id, safe='')}/state")

    def healthy(self) -> bool:
        """``GET /healthz`` answers 2xx."""
        try:
            self._request("GET", "/healthz")
            return True
        except (ApiError, OSError):
            return False

    def ready(self) -> bool:
        """``GET /readyz`` answers 2xx (scenarios and policies loaded)."""
        try:
            self._request("GET", "/readyz")
            return True
        except (ApiError, OSError):
            return False
