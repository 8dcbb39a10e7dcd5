"""The live operator console: a web page that shows one bench (or several) and steers it.

Plain-Python cores (no rclpy): :mod:`.samples` (the plotted window), :mod:`.health`
(/diagnostics and the banners), :mod:`.last_step` (metrics of the step under way),
:mod:`.bench_state` (one bench's readouts), :mod:`.fleet` (every bench's summary, the
tiles' thinned streams), :mod:`.console_parameters` (the options as ROS parameters),
:mod:`.controls` (what a control request may say), :mod:`.instructor` (group selection,
profiles checked against each bench's limits, their schedule), :mod:`.fleet_checks` (the
last commissioning beside the fleet's median), :mod:`.run_export` (a recording as MCAP and
CSV), :mod:`.rate_limit`, :mod:`.access` (loopback, tokens and roles, origin),
:mod:`.runs` (the last run's figure and metrics), :mod:`.hub` (the thread-safe meeting
point of node and server) and :mod:`.server` (aiohttp: the pages, their WebSockets and the
control API). The ROS side is thin: :mod:`.node` moves messages and
service calls, :mod:`.cli` is the ``console`` executable, :mod:`.graph` adds a console to an
in-process graph. See docs/console.md.
"""
