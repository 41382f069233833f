"""The report from the store or a results folder: what it reads (report_data) and what it writes (report);
the tables and figures themselves are in reports/."""
