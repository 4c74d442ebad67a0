# nuplan-devkit planner config: copy into nuplan/planning/script/config/simulation/planner/
# and run with planner=hoplan_planner. The maps root is the devkit's own (NUPLAN_MAPS_ROOT).
hoplan_planner:
  _target_: hoplan.nuplan.HoplanPlanner
  _convert_: 'all'
  map_root: ${oc.env:NUPLAN_MAPS_ROOT}
  options: []        # KEY=VALUE planner options, as hoplan simulate --planner-option
