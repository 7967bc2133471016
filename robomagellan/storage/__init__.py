"""What a run keeps on disk between runs: computed tables, loaded back instead of built again.

An adapter: the planner's site tables (:mod:`.planner_sites`, the planner's
``SiteStore``) and the simulator's arrays (:mod:`.arrays`) behind one way of
writing a file whole (:mod:`.files`). What is loaded is what would have been
built, so a run is the same run with or without it.
"""
