"""Studies (SPEC 12): variants x seeds as tasks, in-process or on Ray, and their report."""
