"""The OpenAPI document: every route, every response field described, units named."""

from __future__ import annotations

from tests.server.api.helpers import API

ROUTES = {
    ("post", "/searches"), ("get", "/searches"), ("get", "/searches/{search_id}"),
    ("post", "/searches/{search_id}/cancel"), ("get", "/searches/{search_id}/candidates"),
    ("get", "/searches/{search_id}/runs/{run_id}/model.onnx"),
    ("get", "/searches/{search_id}/runs/{run_id}/overlay.png"),
    ("get", "/searches/{search_id}/runs/{run_id}/metrics.json"),
    ("get", "/searches/{search_id}/runs/{run_id}/weights.pt"),
    ("get", "/searches/{search_id}/runs/{run_id}/model.tflite"),
    ("get", "/searches/{search_id}/runs/{run_id}/model_int8.tflite"),
    *(("get", f"/searches/{{search_id}}/finals/{{final_id}}/{name}") for name in (
        "model.onnx", "overlay.png", "metrics.json", "weights.pt", "model.tflite", "model_int8.tflite")),
    ("get", "/searches/{search_id}/front"),
    ("get", "/searches/{search_id}/measurements"), ("post", "/searches/{search_id}/calibrate"),
    ("get", "/searches/{search_id}/columns"), ("get", "/searches/{search_id}/candidates/{candidate_id}"),
    ("get", "/searches/{search_id}/report.html"), ("get", "/team"),
    ("get", "/datasets"), ("post", "/datasets"), ("get", "/health"),
    ("get", "/devices"), ("get", "/devices/{name}"), ("post", "/devices"), ("post", "/devices/calibrate"),
    ("get", "/worker/datasets/{snapshot}"),
}


def test_every_route_is_documented(api_client):
    doc = api_client.get("/openapi.json").json()
    found = {(method, path.removeprefix(API)) for path, ops in doc["paths"].items() for method in ops}
    assert found == ROUTES
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            assert op.get("description") or op.get("summary"), (method, path)
            if path != f"{API}/health":
                assert "401" in op["responses"], (method, path)


def test_fields_carry_descriptions_with_units(api_client):
    schemas = api_client.get("/openapi.json").json()["components"]["schemas"]
    candidate = schemas["CandidateOut"]["properties"]
    assert candidate["flops"]["description"] == "Flops (2 × MAC of every convolution)"
    assert "seconds" in candidate["predicted_latency_s"]["description"]
    assert "seconds" in candidate["train_seconds"]["description"]
    assert "bytes" in candidate["flash_bytes"]["description"]
    assert "bytes" in candidate["peak_ram_bytes"]["description"]
    assert "seconds" in schemas["RunOut"]["properties"]["predicted_latency_budget_s"]["description"]
    for name in ("CandidateOut", "RunOut", "SearchOut", "SearchSummary", "SearchRequest", "FinalOut", "ValAccuracy",
                 "Progress", "Artifacts", "Recipe", "DatasetOut", "HealthOut", "JudgedBy", "DeviceProfileOut",
                 "CalibrationOut", "Measurement", "DeviceRequest", "CalibrationRequest", "Measured", "MeasuredFigures",
                 "PredictedFigures", "FinalFits", "BoardMeasurementOut", "SearchCalibrationRequest"):
        for field, spec in schemas[name]["properties"].items():
            assert spec.get("description"), f"{name}.{field} has no description"


def test_the_genome_is_described_with_its_blocks(api_client):
    schemas = api_client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["CandidateOut"]["properties"]["genome"]["$ref"] == "#/components/schemas/Genome"
    genome = schemas["Genome"]
    assert genome["required"] == ["input_size", "head_filters", "blocks"]
    assert genome["properties"]["blocks"]["items"] == {"$ref": "#/components/schemas/Block"}
    block = schemas["Block"]["properties"]
    assert list(block) == ["expand_filters", "kernel_size", "stride", "activation", "filters"]
    assert block["stride"]["enum"] == [1, 2] and block["activation"]["enum"] == ["relu6", "hard_swish"]
    for name in ("Genome", "Block"):
        for field, spec in schemas[name]["properties"].items():
            assert spec.get("description"), f"{name}.{field} has no description"
    assert "pixels" in genome["properties"]["input_size"]["description"]


def test_statuses_are_the_contracts(api_client):
    schemas = api_client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["SearchStatus"]["enum"] == ["queued", "running", "succeeded", "failed", "cancelled"]
    assert schemas["CandidateStatus"]["enum"] == ["queued", "running", "succeeded", "failed", "rejected", "cached"]
    for name in ("SearchSummary", "RunOut", "FinalOut", "CandidateOut"):
        assert schemas[name]["properties"]["status"]["description"]


def test_the_dataset_names_are_the_catalogs_as_it_is_now(api_client, settings, tmp_path):
    from core.datasets.catalog import register_dataset

    def names():
        doc = api_client.get("/openapi.json").json()
        return doc["components"]["schemas"]["SearchRequest"]["properties"]["dataset"]["enum"]

    assert names() == ["synthetic"]
    (tmp_path / "umd").mkdir()
    register_dataset("umd-small", "umd", tmp_path / "umd", settings.datasets_dir)
    assert names() == ["synthetic", "umd-small"]


def test_a_wrong_method_names_every_method_of_the_path(api_client, auth):
    for method, path, allowed in [("OPTIONS", "/searches", "GET, POST"), ("DELETE", "/searches/1", "GET"),
                                  ("GET", "/searches/1/cancel", "POST"), ("PUT", "/devices", "GET, POST"),
                                  ("OPTIONS", "/devices/calibrate", "POST"), ("DELETE", "/devices/myboard", "GET")]:
        response = api_client.request(method, f"{API}{path}", headers=auth)
        assert response.status_code == 405 and response.headers["allow"] == allowed
        assert response.json() == {"detail": "Method Not Allowed"}


def test_every_route_documents_its_errors(api_client):
    paths = api_client.get("/openapi.json").json()["paths"]
    for path, operations in paths.items():
        for method, operation in operations.items():
            documented = set(operation["responses"])
            if path != f"{API}/health":
                assert {"401", "503"} <= documented, (method, path)
            if "{search_id}" in path:
                assert {"404", "422"} <= documented, (method, path)
    assert "413" in paths[f"{API}/searches"]["post"]["responses"]
    assert "409" in paths[f"{API}/searches/{{search_id}}/cancel"]["post"]["responses"]
    for path in ("/devices", "/devices/calibrate"):
        assert {"201", "409", "413", "422"} <= set(paths[f"{API}{path}"]["post"]["responses"]), path
    assert {"404", "422"} <= set(paths[f"{API}/devices/{{name}}"]["get"]["responses"])
    assert "503" in paths[f"{API}/health"]["get"]["responses"]


def test_the_enforced_limits_are_in_the_document(api_client):
    schemas = api_client.get("/openapi.json").json()["components"]["schemas"]
    multipliers = schemas["SearchRequest"]["properties"]["flops_multipliers"]
    assert (multipliers["items"]["minimum"], multipliers["items"]["maximum"]) == (0.25, 6.0)
    assert multipliers["maxItems"] == 32 and multipliers["minItems"] == 1
    space = schemas["SearchSpaceOverrides"]["properties"]
    assert space["strides"]["anyOf"][0]["maxItems"] == 2
    assert "within [1, 1024]" in space["input_size"]["description"]
    parameters = {p["name"]: p for p in api_client.get("/openapi.json").json()["paths"][
        f"{API}/searches/{{search_id}}/candidates"]["get"]["parameters"]}
    assert {"-penalty", "val_accuracy.mean"} <= set(parameters["sort"]["schema"]["enum"])
    assert parameters["offset"]["schema"]["maximum"] == 2**31 - 1
    assert parameters["search_id"]["schema"]["maximum"] == 2**31 - 1
