"""Figures and views: matplotlib figures (``training``, ``trajectory``), and the Foxglove scene of
a slot — ``scene`` (the pure scene builder), ``assignments_view`` (the one reader of the
assignments record's link and outcome fields), ``fxschema`` (the Foxglove SDK's schemas and a
strict check against them), ``scene_file`` (scene topics in results files, the record tap),
``scene_plot`` (the scene drawn with matplotlib), ``live`` / ``live_worker`` (the live Foxglove
view), ``layout`` (the Foxglove layout)."""
