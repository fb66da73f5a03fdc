"""The benchmark of random reach-and-grasp problems (``reachgrasp bench``): cases, runs, report."""
