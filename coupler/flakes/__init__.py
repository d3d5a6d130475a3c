"""The falling-snowflake animation over a case's final snow."""
