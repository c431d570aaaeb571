# bench/: this stage is not built yet (see DESIGN.md §1); its targets will be declared here.
