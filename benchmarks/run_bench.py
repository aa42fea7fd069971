"""Run flightid's benchmarks (the same tables as ``flightid bench``)."""

from flightid.evidence.bench import closed_loop_table, format_tables, identifier_table, scaling_table

if __name__ == "__main__":
    print(format_tables(identifier_table(), closed_loop_table(), scaling_table()))
