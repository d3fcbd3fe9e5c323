"""The paper's comparative study: planners, sweep, report, Moving AI maps, the worked example."""
