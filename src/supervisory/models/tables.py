def system_from_table(table, field="scenario.system"): raise NotImplementedError
