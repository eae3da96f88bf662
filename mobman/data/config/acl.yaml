# Who may do what on an authenticated mobman bus (enforced by the router: `mobman router --acl`).
#
# Every service connects to the router in client mode with its own user name and password (the
# router checks them against its dictionary); the router then allows only the messages below,
# for the listed key expressions under the stack's prefix ("{p}"), and denies everything else.
# "publish" = put; "subscribe" = declare a subscriber and receive puts; "serve" = declare a
# queryable and reply; "call" = send queries and receive replies; "alive" = liveliness token;
# "watch" = liveliness subscriber/query. Every typed publisher also holds a liveliness token
# "{p}/_pub/<session>/<type>/<key>" (what `mobman topic list` reads); mobman/bus/acl.py lets each
# role declare the tokens of exactly what it may publish, so they need no line here.
#
# The property this file guarantees: only the simulator publishes joint states, only controller
# hosts publish efforts, only the supervisor installs claim tables, and only the operator (the
# `mobman control` CLI) may call switch.

roles:
  sim:
    users: [sim]
    publish: ["{p}/*/joint_states", "{p}/*/ground_truth", "{p}/sim/clock", "{p}/activity/sim"]
    subscribe: ["{p}/*/effort_command/*"]
    serve: ["{p}/sim/**"]
    alive: ["{p}/alive/sim"]
    watch: ["{p}/alive/sim"]  # its container's health check (python -m mobman.bus.health) asks for its own token
  controller_host:
    users: [twil_ctrl, wam_ctrl, wam_ctrl_backup]
    publish: ["{p}/*/effort_command/*", "{p}/*/*/status", "{p}/*/odometry", "{p}/activity/*"]
    subscribe: ["{p}/*/joint_states", "{p}/*/*/reference", "{p}/ident/*/estimate"]
    serve: ["{p}/host/**"]
    alive: ["{p}/alive/host/*"]
    watch: ["{p}/alive/host/*"]
  supervisor:
    users: [supervisor]
    publish: ["{p}/activity/supervisor"]
    subscribe: ["{p}/activity/**", "{p}/*/*/status"]
    call: ["{p}/sim/get_claims", "{p}/sim/set_claims", "{p}/sim/list_interfaces", "{p}/sim/stats", "{p}/host/**"]
    serve: ["{p}/supervisor/**"]
    alive: ["{p}/alive/supervisor"]
    watch: ["{p}/alive/**"]
  ident:
    users: [ident]
    publish: ["{p}/ident/*/estimate", "{p}/activity/ident"]
    subscribe: ["{p}/*/joint_states"]
    serve: ["{p}/ident/**"]
    call: ["{p}/supervisor/set_parameters"]
    alive: ["{p}/alive/ident"]
    watch: ["{p}/alive/ident"]
  recorder:
    users: [recorder]
    subscribe: ["{p}/**"]
    alive: ["{p}/alive/recorder"]
    watch: ["{p}/alive/**"]
  operator:
    users: [operator]
    publish: ["{p}/*/*/reference"]
    subscribe: ["{p}/**"]
    call: ["{p}/supervisor/**", "{p}/ident/**", "{p}/player/**",
           "{p}/sim/pause", "{p}/sim/resume", "{p}/sim/step", "{p}/sim/reset", "{p}/sim/stats",
           "{p}/sim/set_initial_state", "{p}/sim/get_claims", "{p}/sim/list_interfaces"]
    watch: ["{p}/alive/**", "{p}/_pub/**"]
  viewer:
    users: [viewer]
    subscribe: ["{p}/**"]
    watch: ["{p}/alive/**", "{p}/_pub/**"]
