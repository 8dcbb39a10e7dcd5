"""The controller's parameters through its own services, as ``ros2 param`` does.

Read: ``form`` and ``setpoint_limits``, then the active law's parameters (their names from the
law's schema, :func:`~.controls.law_schema`), and the descriptor of ``form`` (whose constraints
or description list the forms it takes). Set: ``set_parameters`` for one parameter,
``set_parameters_atomically`` for several, each typed as its schema declares it, so the
controller validates the whole change and a refusal comes back with its reason.
"""

from __future__ import annotations

import time
from concurrent.futures import Future

from rclpy.parameter import Parameter, parameter_value_to_python

from pt326_control.console.bench_link import SHOWN_PARAMETERS, BenchLink
from pt326_control.console.controls import form_choices, law_schema, settable

#: a parameter's type as its schema names it -> as rclpy sets it
TYPES = {"bool": Parameter.Type.BOOL, "integer": Parameter.Type.INTEGER,
         "double": Parameter.Type.DOUBLE, "string": Parameter.Type.STRING,
         "bool_array": Parameter.Type.BOOL_ARRAY, "integer_array": Parameter.Type.INTEGER_ARRAY,
         "double_array": Parameter.Type.DOUBLE_ARRAY,
         "string_array": Parameter.Type.STRING_ARRAY}


def fetch_parameters(link: BenchLink) -> None:
    """Ask for ``form`` and the loop's shown parameters, then the active law's (and the
    form's descriptor once); the answers go to the bench's state when they arrive."""
    client = link.parameters

    def got_law(shown: dict, names: list[str], f):
        values = {**shown, **{n: parameter_value_to_python(v)
                              for n, v in zip(names, f.result().values)}}
        link.hub.update(link.namespace, lambda s: s.on_controller_parameters(
            values, link.form_choices or ([values["form"]] if values.get("form") else [])),
            wake=True)

    def got_shown(f):
        shown = {n: parameter_value_to_python(v)
                 for n, v in zip(SHOWN_PARAMETERS, f.result().values)}
        names = [p["name"] for p in law_schema(shown.get("form"))]
        client.get_parameters(names).add_done_callback(
            lambda g: got_law(shown, names, g))

    def got_descriptor(f):
        descriptors = f.result().descriptors
        if descriptors:
            d = descriptors[0]
            link.form_choices = form_choices(d.description, d.additional_constraints, None)
        client.get_parameters(list(SHOWN_PARAMETERS)).add_done_callback(got_shown)

    if link.form_choices is None:
        client.describe_parameters(["form"]).add_done_callback(got_descriptor)
    else:
        client.get_parameters(list(SHOWN_PARAMETERS)).add_done_callback(got_shown)


def set_parameters(link: BenchLink, values: dict, future: Future) -> None:
    client = link.parameters
    if not client.services_are_ready():
        future.set_result((False, f"no parameter services at {link.controller_name}: "
                                  "is switching_pi running?"))
        return
    schema = settable()
    params = [Parameter(name, TYPES[schema[name].type_name], value)
              for name, value in values.items()]
    names = ", ".join(values)

    def finish(ok: bool, reason: str) -> None:
        message = (f"{link.controller_name} took {names}" if ok else
                   f"{link.controller_name} refused {names}: {reason or 'no reason given'}")
        link.hub.update(link.namespace, lambda s: s.set_result("parameters", ok, message,
                                                               time.time()), wake=True)
        fetch_parameters(link)
        future.set_result((ok, message))

    if len(params) == 1:
        client.set_parameters(params).add_done_callback(
            lambda f: finish(f.result().results[0].successful, f.result().results[0].reason))
    else:
        client.set_parameters_atomically(params).add_done_callback(
            lambda f: finish(f.result().result.successful, f.result().result.reason))
