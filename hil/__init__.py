"""The bridge: assembles a stand, runs profiles safely, records, reports; the `hil` CLI."""
