"""The `gmpp` command line: argument parsing, progress and printing over the gmpp_data / gmpp_models libraries."""
