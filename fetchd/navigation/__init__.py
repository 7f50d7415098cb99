"""Navigation: the pure, testable core of mapped and vision-only navigation.

Everything here is free of threads, clocks and drivers: each piece takes its
inputs (frames with their capture poses, grids, observations, the time ``now``)
as arguments and returns data or an action. A ``Navigator`` running on its own
thread (never the control loop's) composes them — integrate frames into the
:class:`~fetchd.navigation.grid.OccupancyGrid`, pick a frontier, plan with
:func:`~fetchd.navigation.astar.plan`, follow with
:class:`~fetchd.navigation.follower.PathFollower` and send its commands through
``robot.drive(linear, angular, duration, source="nav")``.

Modules, each named for what it holds:

* ``params``      — the ``[navigation]`` config section as defaults and overrides
* ``lines``       — vectorised Bresenham-equivalent line traversal and line of sight
* ``raycast``     — depth frame → world-space rays and the rules that classify them
* ``grid``        — the log-odds occupancy grid with the two-viewpoint certainty rule
* ``astar``       — 8-connected A* with an expansion cap, and path simplification
* ``planner``     — A* in world coordinates on the inflated grid (what the navigator calls)
* ``frontiers``   — frontier clusters, their filters, ranking and blacklist
* ``reactive``    — the forward-corridor depth check
* ``commands``    — the ``Command`` values every controller returns
* ``sighting``    — a target sighting as the controllers consume it
* ``follower``    — proportional heading control along a waypoint path
* ``approach``    — the mapped-mode approach rules (standoff, drift re-centring)
* ``vision``      — the vision-only mode as a state machine (scan, roam, centre, drive)
* ``route``       — what the robot plans on (known free space, swept footprint) and to where
* ``target_kinds``— head tilt and standoff for objects, tag bins and people

and the threaded parts that compose them:

* ``navigator``   — the ``Navigator``: requests, jobs, one cycle per camera frame, events
* ``mapped``      — its mapped-mode behaviours: scan, frontier exploration, travel, approach
* ``job``         — the state of the one job it runs
* ``map_image``   — the grid drawn as a picture
* ``synthetic``   — analytic depth frames of box worlds (tests and benchmarks)

One cycle of a mapped-mode navigator thread, in outline::

    frame = camera.read(timeout)                        # never on the control loop's thread
    grid.integrate(frame, pose_buffer.at(frame.stamp))  # the pose at capture, not the latest
    if need_goal:
        report = frontiers_of(grid, odom.pose, cfg, blacklist=bl, sighting=last_sighting)
        plan = plan_path(grid, (odom.pose.x, odom.pose.y), report.best.goal, cfg)
        follower.set_path(plan.waypoints) if plan.ok else bl.add(report.best.goal, now, plan.reason)
    cmd = follower.update(now, odom.pose, forward_clearance(frame, cfg).distance)
    if cmd.kind == "drive":
        robot.drive(cmd.linear, cmd.angular, cmd.duration, source="nav")
    else:
        robot.stop()                                    # and replan / report, as cmd.kind says
"""
