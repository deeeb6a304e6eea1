"""The paper's tables and figures as commands (``fourpin table1 | table2 | figures``)."""
